//! Compiles every shader under `glsl/` to SPIR-V with shaderc.
//!
//! - `glsl/filters/NAME.glsl` holds one filter body; it is compiled once per
//!   execution path in `glsl/paths/` (compute on images, compute on packed
//!   buffers, fragment), giving `NAME.PATH.spv`.
//! - Any other `*.vert|*.frag|*.comp` outside `include/`, `filters/` and
//!   `paths/` is compiled on its own (`present/fullscreen.vert` ->
//!   `fullscreen.vert.spv`).
//! - `#include "x.glsl"` resolves relative to the including file, then to
//!   `glsl/`.
//!
//! The modules go to `$OUT_DIR/spirv/` and are embedded through the generated
//! `$OUT_DIR/shaders.rs`. `spirv/` in the repository is a committed copy for
//! people who read or diff SPIR-V; `NPR_WRITE_SPIRV=1 cargo build` refreshes it
//! and the `spirv_copy_in_step` test fails when it drifts.
//! A GLSL error fails the build with `glsl/file:line: message`.
//! The modules compile in parallel, one shaderc compiler per core; under
//! `cargo clippy` unoptimized (nothing runs them there).
extern crate glslang_static;

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

const PATHS: &[(&str, shaderc::ShaderKind)] = &[
    ("compute_image", shaderc::ShaderKind::Compute),
    ("compute_buffer", shaderc::ShaderKind::Compute),
    ("compute_buffer2", shaderc::ShaderKind::Compute),
    ("fragment", shaderc::ShaderKind::Fragment),
];

/// A module to compile: its name, source, name in messages and stage.
type Job = (String, String, String, shaderc::ShaderKind);
type Compiled = Result<Vec<u32>, String>;

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("glsl");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let spv_dir = out.join("spirv");
    fs::create_dir_all(&spv_dir).unwrap();
    println!("cargo:rerun-if-changed=glsl");
    println!("cargo:rerun-if-env-changed=NPR_WRITE_SPIRV");

    // (module, source, name for messages, kind), compiled below.
    let mut jobs: Vec<Job> = Vec::new();

    let mut sources = Vec::new();
    walk(&root, &mut sources);
    sources.sort();
    for file in &sources {
        println!("cargo:rerun-if-changed={}", file.display());
    }

    let filters_dir = root.join("filters");
    for file in sources
        .iter()
        .filter(|f| f.parent() == Some(filters_dir.as_path()))
    {
        if file.extension().is_none_or(|e| e != "glsl") {
            continue;
        }
        let name = file.file_stem().unwrap().to_string_lossy().to_string();
        for (path, kind) in PATHS {
            // The generated root names the real files, so errors point at them.
            let src = format!(
                "#version 450\n#extension GL_GOOGLE_include_directive : require\n\
                 #extension GL_EXT_control_flow_attributes : require\n\
                 #include \"include/filter_api.glsl\"\n#include \"filters/{name}.glsl\"\n\
                 #include \"paths/{path}.glsl\"\n"
            );
            let module = format!("{name}.{path}");
            jobs.push((module.clone(), src, format!("<{module}>"), *kind));
        }
    }

    for file in &sources {
        let rel = file.strip_prefix(&root).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        if ["include", "filters", "paths"].contains(&top.as_ref()) {
            continue;
        }
        let kind = match file.extension().and_then(|e| e.to_str()) {
            Some("vert") => shaderc::ShaderKind::Vertex,
            Some("frag") => shaderc::ShaderKind::Fragment,
            Some("comp") => shaderc::ShaderKind::Compute,
            _ => continue,
        };
        let src = fs::read_to_string(file).unwrap();
        let module = file.file_name().unwrap().to_string_lossy().to_string();
        jobs.push((module, src, rel.to_string_lossy().to_string(), kind));
    }

    // Under clippy the modules are only embedded, never run: compile them
    // unoptimized (errors still fail the check; spirv-opt's unrolling is
    // most of the two minutes a build spends here).
    let optimize = !std::env::var("RUSTC_WORKSPACE_WRAPPER").is_ok_and(|w| w.contains("clippy"));
    let results = compile_all(&root, &jobs, optimize);
    let mut errors = Vec::new();
    let mut modules: Vec<(String, PathBuf)> = Vec::new();
    for ((module, ..), result) in jobs.iter().zip(results) {
        match result {
            Ok(words) => modules.push((module.clone(), write(&spv_dir, module, &words))),
            Err(e) => errors.push(e),
        }
    }

    if !errors.is_empty() {
        for e in &errors {
            for line in e.lines() {
                println!("cargo:warning={line}");
            }
        }
        panic!("GLSL compilation failed:\n{}", errors.join("\n"));
    }

    let mut table = String::from(
        "/// Every compiled SPIR-V module, by name (`mean.compute_buffer`, `fullscreen.vert`).\n\
         pub const SHADERS: &[(&str, &[u8])] = &[\n",
    );
    for (module, file) in &modules {
        writeln!(
            table,
            "    ({module:?}, include_bytes!({:?})),",
            file.display().to_string()
        )
        .unwrap();
    }
    table.push_str("];\n");
    fs::write(out.join("shaders.rs"), table).unwrap();

    // Never from a clippy run: the committed copy is the optimized build.
    if optimize && std::env::var_os("NPR_WRITE_SPIRV").is_some() {
        let copy = root.parent().unwrap().join("spirv");
        fs::create_dir_all(&copy).unwrap();
        for entry in fs::read_dir(&copy).unwrap().flatten() {
            if entry.path().extension().is_some_and(|e| e == "spv") {
                fs::remove_file(entry.path()).unwrap();
            }
        }
        for (module, file) in &modules {
            fs::copy(file, copy.join(format!("{module}.spv"))).unwrap();
        }
    }
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        if p.is_dir() {
            walk(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn write(dir: &Path, module: &str, words: &[u32]) -> PathBuf {
    let path = dir.join(format!("{module}.spv"));
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    fs::write(&path, bytes).unwrap();
    path
}

/// Every job's SPIR-V or message, in the jobs' order, compiled on all cores
/// (one compiler per thread): the modules are independent.
fn compile_all(root: &Path, jobs: &[Job], optimize: bool) -> Vec<Compiled> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Compiled>>> = Mutex::new(jobs.iter().map(|_| None).collect());
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..threads.min(jobs.len()) {
            s.spawn(|| {
                let compiler = shaderc::Compiler::new().expect("shaderc compiler");
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((_, src, name, kind)) = jobs.get(i) else {
                        break;
                    };
                    let r = compile(&compiler, root, src, name, *kind, optimize);
                    results.lock().unwrap()[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|r| r.expect("every job compiled"))
        .collect()
}

fn compile(
    compiler: &shaderc::Compiler,
    root: &Path,
    src: &str,
    name: &str,
    kind: shaderc::ShaderKind,
    optimize: bool,
) -> Result<Vec<u32>, String> {
    let mut options = shaderc::CompileOptions::new().unwrap();
    options.set_target_env(
        shaderc::TargetEnv::Vulkan,
        shaderc::EnvVersion::Vulkan1_3 as u32,
    );
    if optimize {
        options.set_optimization_level(shaderc::OptimizationLevel::Performance);
    }
    options.set_warnings_as_errors();
    let root = root.to_path_buf();
    options.set_include_callback(move |requested, _ty, requester, _depth| {
        let from = Path::new(requester).parent().map(|p| root.join(p));
        let candidates = from.into_iter().chain(std::iter::once(root.clone()));
        for base in candidates {
            let path = base.join(requested);
            if let Ok(content) = fs::read_to_string(&path) {
                let rel = path.strip_prefix(&root).unwrap_or(&path);
                return Ok(shaderc::ResolvedInclude {
                    resolved_name: rel.to_string_lossy().to_string(),
                    content,
                });
            }
        }
        Err(format!(
            "cannot find include \"{requested}\" (from {requester})"
        ))
    });
    compiler
        .compile_into_spirv(src, kind, name, "main", Some(&options))
        .map(|r| r.as_binary().to_vec())
        // shaderc reports `file:line: error: ...`; prefix glsl/ so the
        // path is relative to the repository root.
        .map_err(|e| {
            e.to_string()
                .lines()
                .map(|l| {
                    let mut parts = l.splitn(3, ':');
                    let (file, line) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
                    let located = !file.starts_with('<') && line.trim().parse::<u32>().is_ok();
                    if located {
                        format!("glsl/{l}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
        })
}
