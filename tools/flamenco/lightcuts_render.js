// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type "Lightcuts Render": renders a frame range of a .blend
// with the Lightcuts engine (blender -b FILE -E LIGHTCUTS ...), one task per
// chunk of frames, into multilayer EXRs (Combined and the Lightcuts passes).
//
// Install: copy this file into the Flamenco Manager's scripts/ folder (beside
// the flamenco-manager executable) and restart the Manager; the job type then
// appears in the Flamenco add-on's job types in Blender.
// Every worker needs the Lightcuts extension installed in its Blender
// (blender -c extension install-file -r user_default --enable lightcuts-*.zip);
// a task on a worker without it fails at once rather than rendering with
// another engine. The visibility-grid cache folder should be on the farm's
// shared storage, so that a scene's view-independent preprocess is built once
// and loaded by every other worker and frame (README "Render farms").

const JOB_TYPE = {
    label: "Lightcuts Render",
    description: "Render a frame range with the Lightcuts engine (multilayer EXR with the Lightcuts passes)",
    settings: [
        // Set by the artist when submitting:
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frames to render, e.g. '47', '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 1, propargs: { min: 1 }, visible: "submission",
          description: "Frames per Blender task (frames of one task share one Blender start-up)" },
        { key: "render_output_root", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Folder on the shared storage for the rendered frames (a folder per job inside it)" },
        { key: "cache_dir", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Lightcuts' cache folder (visibility grids) on the shared storage every worker mounts" },
        { key: "render_output_path", type: "string", subtype: "file_path", editable: false,
          eval: "str(Path(abspath(settings.render_output_root), jobname, '######'))",
          description: "Where the frames are written (#### = frame number)" },

        // Evaluated in Blender when the job is submitted:
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "The .blend file to render" },
        { key: "scene", type: "string", required: true, eval: "C.scene.name", visible: "web",
          description: "Name of the scene to render" },
    ]
};

// Run by Blender (--python-expr) before it renders: the cache folder on the
// shared storage, and a clear failure when the engine is not installed.
function setupExpression(cacheDir) {
    return [
        "import os, sys, bpy",
        `os.environ['LIGHTCUTS_CACHE_DIR'] = ${JSON.stringify(cacheDir)}`,
        "engines = {e.bl_idname for e in bpy.types.RenderEngine.__subclasses__()}",
        "'LIGHTCUTS' in engines or sys.exit('Lightcuts Render: the Lightcuts extension is not installed "
            + "in this worker\\'s Blender')",
    ].join("; ");
}

function compileJob(job) {
    print("Lightcuts Render job submitted");
    const settings = job.settings;
    if (!settings.render_output_path) {
        throw "no render_output_path setting";
    }
    if (!settings.cache_dir) {
        throw "no cache_dir setting: Lightcuts needs a cache folder on the shared storage";
    }
    const renderOutput = settings.render_output_path;
    const renderDir = path.dirname(renderOutput);

    let baseArgs = [];
    if (settings.scene) {
        baseArgs = baseArgs.concat(["--scene", settings.scene]);
    }
    // Blender reads its arguments in order: the set-up expression and the
    // engine come before the frames they apply to.
    baseArgs = baseArgs.concat([
        "--python-exit-code", "1",
        "--python-expr", setupExpression(settings.cache_dir),
        "-E", "LIGHTCUTS",
        "--render-output", path.join(renderDir, path.basename(renderOutput)),
        "--render-format", "OPEN_EXR_MULTILAYER",
    ]);

    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const task = author.Task(`lightcuts-${chunk}`, "blender");
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: settings.blendfile,
            // "1-10" -> Blender's "1..10"
            args: baseArgs.concat(["--render-frame", chunk.replaceAll("-", "..")]),
        }));
        job.addTask(task);
    }
}
