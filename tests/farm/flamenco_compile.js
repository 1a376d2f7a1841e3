// Compiles a Flamenco job type script the way Flamenco Manager does, with a stand-in for
// the globals the Manager gives job compiler scripts (internal/manager/job_compilers:
// `author.Task/Command`, `job.addTask`, `task.addCommand/addDependency`, `frameChunker`,
// `frameCount`, `print`, `path`), and prints the authored job as JSON.
//
//   node flamenco_compile.js JOB_TYPE.js ['{"setting": value, ...}']
//
// The job's settings are the job type's defaults, overridden by the JSON argument. The
// stand-in is strict where Flamenco is: unknown setting types, a missing required
// setting, a task without a name or type, a dependency on a task never added.
"use strict";
const fs = require("fs");
const vm = require("vm");

const [scriptPath, overridesJson] = process.argv.slice(2);
if (!scriptPath) {
    console.error("usage: node flamenco_compile.js JOB_TYPE.js [SETTINGS_JSON]");
    process.exit(2);
}

// Flamenco's frame grammar: comma-separated `N` and `A-B` (`A..B` is Blender's spelling),
// deduplicated and sorted; chunks are consecutive frames of that list, written back with
// runs merged ("1-3", "5", "7,8").
function explode(range) {
    const frames = new Set();
    for (const part of String(range).replaceAll("..", "-").split(",")) {
        const ends = part.split("-").map((s) => s.trim());
        const num = (s) => {
            if (!/^\d+$/.test(s)) throw new Error(`invalid range "${range}": ${part}`);
            return parseInt(s, 10);
        };
        if (ends.length === 1) frames.add(num(ends[0]));
        else if (ends.length === 2) for (let f = num(ends[0]); f <= num(ends[1]); f++) frames.add(f);
        else throw new Error(`invalid range "${range}": ${part}`);
    }
    return [...frames].sort((a, b) => a - b);
}
function merge(frames) {
    const out = [];
    let start = frames[0], prev = frames[0];
    const flush = (a, b) => {
        if (a === b) out.push(`${a}`);
        else if (a + 1 === b) out.push(`${a}`, `${b}`);
        else out.push(`${a}-${b}`);
    };
    for (const f of frames.slice(1)) {
        if (f > prev + 1) { flush(start, prev); start = f; }
        prev = f;
    }
    flush(start, prev);
    return out.join(",");
}
function frameChunker(range, chunkSize) {
    if (!(chunkSize >= 1)) throw new Error(`invalid chunk size, must be positive number: ${chunkSize}`);
    const frames = explode(range);
    if (frames.length === 0) throw new Error(`invalid range "${range}": empty range`);
    const chunks = [];
    for (let i = 0; i < frames.length; i += chunkSize) chunks.push(merge(frames.slice(i, i + chunkSize)));
    return chunks;
}

let nextId = 0;
const author = {
    Task(name, type) {
        if (!String(name || "").trim()) throw new Error("author.Task(name, type): name is required");
        if (!String(type || "").trim()) throw new Error("author.Task(name, type): type is required");
        const task = {
            uuid: `task-${nextId++}`, name, type, commands: [], dependencies: [],
            addCommand(c) { this.commands.push(c); },
            addDependency(t) { this.dependencies.push(t); },
        };
        return task;
    },
    Command(name, parameters, totalStepCount) {
        return { name, parameters, totalStepCount: totalStepCount || 0 };
    },
};

const source = fs.readFileSync(scriptPath, "utf8");
const context = vm.createContext({
    author, frameChunker, frameCount: (r) => explode(r).length,
    print: (...args) => console.error("print:", ...args),
    alert: (...args) => console.error("alert:", ...args),
    path: require("path"),
});
vm.runInContext(`${source}\n;globalThis.__jobType = JOB_TYPE; globalThis.__compile = compileJob;`, context,
    { filename: scriptPath });
const jobType = context.__jobType;

const settingTypes = new Set(["string", "int32", "float", "bool"]);
const settings = {};
for (const s of jobType.settings) {
    if (!settingTypes.has(s.type)) throw new Error(`setting ${s.key}: unknown type ${s.type}`);
    if (s.default !== undefined) settings[s.key] = s.default;
}
Object.assign(settings, overridesJson ? JSON.parse(overridesJson) : {});
for (const s of jobType.settings) {
    if (s.required && (settings[s.key] === undefined || settings[s.key] === "")) {
        throw new Error(`setting ${s.key} is required`);
    }
}

const tasks = [];
const job = { name: "test", settings, metadata: {}, addTask(t) { tasks.push(t); } };
context.__compile(job);
const added = new Set(tasks.map((t) => t.uuid));
const out = tasks.map((t) => ({
    name: t.name, type: t.type, commands: t.commands,
    dependencies: t.dependencies.map((d) => {
        if (!added.has(d.uuid)) throw new Error(`task ${t.name} depends on a task never added (${d.name})`);
        return d.name;
    }),
}));
console.log(JSON.stringify({ label: jobType.label, settings, tasks: out }, null, 1));
