"""The Flamenco job type (tools/flamenco/lightcuts_render.js) compiled by
node against stand-ins of the names Flamenco 3's job compiler provides
(author.Task / author.Command, job.addTask, frameChunker, path, print), as
its own job types use them. No Flamenco Manager runs here."""

import json
import os
import shutil
import subprocess

import pytest

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "flamenco", "lightcuts_render.js")

HARNESS = r"""
const fs = require("fs");
const vm = require("vm");
const tasks = [];
const ctx = {
  print: () => {},
  author: {
    Task: (name, type) => ({ name, type, commands: [], addCommand(c) { this.commands.push(c); } }),
    Command: (name, params) => ({ name, params }),
  },
  path: {
    dirname: (p) => p.slice(0, p.lastIndexOf("/")),
    basename: (p) => p.slice(p.lastIndexOf("/") + 1),
    join: (...a) => a.join("/"),
  },
  // Flamenco's frameChunker: "1-10", 4 -> ["1-4", "5-8", "9-10"]
  frameChunker: (frames, size) => {
    const all = [];
    for (const part of String(frames).split(",")) {
      const [a, b] = part.trim().split("-").map(Number);
      for (let f = a; f <= (isNaN(b) ? a : b); f++) all.push(f);
    }
    const out = [];
    for (let i = 0; i < all.length; i += size) {
      const c = all.slice(i, i + size);
      out.push(c.length > 1 ? `${c[0]}-${c[c.length - 1]}` : `${c[0]}`);
    }
    return out;
  },
};
vm.createContext(ctx);
vm.runInContext(fs.readFileSync(process.argv[2], "utf8") + "\n;this.JOB_TYPE = JOB_TYPE;", ctx);
const job = { settings: JSON.parse(process.argv[3]), addTask: (t) => tasks.push(t) };
ctx.compileJob(job);
console.log(JSON.stringify({ jobType: ctx.JOB_TYPE, tasks }));
"""


def _compile(tmp_path, **settings):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node (JavaScript) is not installed: the job type cannot be compiled here")
    harness = tmp_path / "harness.js"
    harness.write_text(HARNESS)
    proc = subprocess.run([node, str(harness), SCRIPT, json.dumps(settings)], capture_output=True, text=True,
                          timeout=60)
    return proc


def test_job_type_compiles_to_one_blender_task_per_chunk(tmp_path):
    proc = _compile(tmp_path, frames="1-10", chunk_size=4, blendfile="/shared/conference.blend",
                    scene="Scene", cache_dir="/shared/lightcuts-cache",
                    render_output_path="/shared/renders/conf/######")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["jobType"]["label"] == "Lightcuts Render"
    keys = {s["key"] for s in out["jobType"]["settings"]}
    assert {"frames", "chunk_size", "blendfile", "cache_dir", "render_output_path"} <= keys
    tasks = out["tasks"]
    assert [t["name"] for t in tasks] == ["lightcuts-1-4", "lightcuts-5-8", "lightcuts-9-10"]
    for task, frames in zip(tasks, ("1..4", "5..8", "9..10")):
        assert task["type"] == "blender"
        [cmd] = task["commands"]
        assert cmd["name"] == "blender-render"
        p = cmd["params"]
        assert p["exe"] == "{blender}" and p["blendfile"] == "/shared/conference.blend"
        args = p["args"]
        # the engine and the set-up before the frames they apply to
        assert args.index("-E") < args.index("--render-frame") and args[args.index("-E") + 1] == "LIGHTCUTS"
        assert args[-2:] == ["--render-frame", frames]
        expr = args[args.index("--python-expr") + 1]
        assert "LIGHTCUTS_CACHE_DIR" in expr and '"/shared/lightcuts-cache"' in expr
        assert args.index("--python-exit-code") < args.index("--python-expr")
        assert args[args.index("--render-format") + 1] == "OPEN_EXR_MULTILAYER"


def test_the_set_up_expression_is_python(tmp_path):
    proc = _compile(tmp_path, frames="3", chunk_size=1, blendfile="/b.blend", scene="S",
                    cache_dir="/shared/it's here", render_output_path="/r/######")
    assert proc.returncode == 0, proc.stderr
    args = json.loads(proc.stdout)["tasks"][0]["commands"][0]["params"]["args"]
    expr = args[args.index("--python-expr") + 1]
    compile(expr, "<python-expr>", "exec")   # valid Python, the quote in the path escaped


def test_a_job_without_cache_folder_is_refused(tmp_path):
    proc = _compile(tmp_path, frames="1-2", chunk_size=1, blendfile="/b.blend", scene="S", cache_dir="",
                    render_output_path="/r/######")
    assert proc.returncode != 0 and "cache_dir" in proc.stderr
