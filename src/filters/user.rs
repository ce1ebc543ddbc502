//! User GLSL filters: a style step may name a GLSL file
//! (`filter = "shaders/my-filter.glsl"`) written against the built-ins'
//! body API (`glsl/include/filter_api.glsl`: a 3x3 `filter_pixel`, or
//! `#define NPR_SAMPLE` and `filter_sample`), with its parameters declared
//! in the step (`params = [{ key = "amount", default = 1.0, min = 0.0,
//! max = 2.0 }, { key = "tint", color = [1.0, 0.8, 0.6] }]`, read as
//! `P(0)`, `P(1..3)` in that order). It is compiled at run time with
//! shaderc for every execution path, as `build.rs` compiles the built-ins
//! but unoptimized, in a child process with memory and time limits (see
//! [`compile_in_child`]); errors name the user's file and line.
//!
//! A style is untrusted: the file must lie inside the style's folder (no
//! absolute paths, no `..`, no symlink out), is read capped, and may
//! include only npr-ar's own GLSL includes, which are embedded.
//!
//! Specs and SPIR-V live for the process (filter specs are `'static`, as
//! the built-ins'): each distinct source and declaration is compiled and
//! kept once, so a reload of unchanged content costs nothing and every
//! edit keeps a few kilobytes.
#![forbid(unsafe_code)]

use super::registry::{ColorDefault, FilterSpec, ParamKind, ParamSpec, BODY_SPEC, MAX_SLOTS};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// npr-ar's GLSL a user filter is compiled with (the only includes it may use).
const EMBEDDED: &[(&str, &str)] = &[
    (
        "include/filter_api.glsl",
        include_str!("../../glsl/include/filter_api.glsl"),
    ),
    (
        "include/buffer_io.glsl",
        include_str!("../../glsl/include/buffer_io.glsl"),
    ),
    (
        "include/buffer_block.glsl",
        include_str!("../../glsl/include/buffer_block.glsl"),
    ),
    (
        "include/color.glsl",
        include_str!("../../glsl/include/color.glsl"),
    ),
    (
        "include/tensor.glsl",
        include_str!("../../glsl/include/tensor.glsl"),
    ),
    (
        "include/separable.glsl",
        include_str!("../../glsl/include/separable.glsl"),
    ),
    (
        "paths/compute_image.glsl",
        include_str!("../../glsl/paths/compute_image.glsl"),
    ),
    (
        "paths/compute_buffer.glsl",
        include_str!("../../glsl/paths/compute_buffer.glsl"),
    ),
    (
        "paths/compute_buffer2.glsl",
        include_str!("../../glsl/paths/compute_buffer2.glsl"),
    ),
    (
        "paths/fragment.glsl",
        include_str!("../../glsl/paths/fragment.glsl"),
    ),
];

const PATHS: &[(&str, shaderc::ShaderKind)] = &[
    ("compute_image", shaderc::ShaderKind::Compute),
    ("compute_buffer", shaderc::ShaderKind::Compute),
    ("compute_buffer2", shaderc::ShaderKind::Compute),
    ("fragment", shaderc::ShaderKind::Fragment),
];

/// Where a user filter came from, for writing the style back out.
#[derive(Debug)]
pub struct UserFilter {
    /// As the style wrote it (relative to the style's folder).
    pub path: String,
    /// The file on disk (watched for hot reload).
    pub file: PathBuf,
    /// The `params = [...]` declaration, as TOML.
    pub declaration: String,
    /// `passes = N`: passes per iteration (a sampling filter's NPR_SUBPASS).
    pub passes: u32,
    /// Its source has a loop: on packed buffers one row of 8 pixels per
    /// invocation (`NPR_ROWS` 1, unless it sets its own) and never fused,
    /// so that lavapipe's 65535 loop iterations an invocation leave each
    /// pixel 8191 (glsl/include/buffer_io.glsl).
    pub loops: bool,
}

/// A user filter problem: where (the GLSL file and line, or none) and what.
#[derive(Debug)]
pub struct UserError {
    pub file: Option<(String, usize)>,
    pub message: String,
}

impl UserError {
    fn plain(message: String) -> UserError {
        UserError {
            file: None,
            message,
        }
    }
}

type Modules = HashMap<String, &'static [u8]>;

/// Compiled user modules by name (`NAME.PATH`, like the built-ins').
static MODULES: Mutex<Option<Modules>> = Mutex::new(None);
/// Specs by content key, so unchanged content is compiled once.
static SPECS: Mutex<Option<HashMap<u64, &'static FilterSpec>>> = Mutex::new(None);

/// A compiled user module (`shaders::spirv` asks here after the built-ins).
pub fn module(name: &str) -> Option<&'static [u8]> {
    let m = MODULES.lock().unwrap_or_else(|e| e.into_inner());
    m.as_ref().and_then(|m| m.get(name).copied())
}

/// The file `written` names, inside `folder` (checked before any read).
pub fn resolve(folder: &Path, written: &str) -> Result<PathBuf, UserError> {
    let rel = Path::new(written);
    let inside = rel
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    if !inside || written.is_empty() {
        return Err(UserError::plain(format!(
            "filter file {}: must be a path inside the style's folder (no absolute path, no ..)",
            crate::limits::excerpt(written)
        )));
    }
    let path = folder.join(rel);
    let real = path
        .canonicalize()
        .map_err(|e| UserError::plain(format!("filter file {}: {e}", path.display())))?;
    let base = folder
        .canonicalize()
        .unwrap_or_else(|_| folder.to_path_buf());
    if !real.starts_with(&base) {
        return Err(UserError::plain(format!(
            "filter file {}: leads out of the style's folder (a symbolic link?)",
            path.display()
        )));
    }
    Ok(path)
}

/// A parameter declaration of a user filter step.
#[derive(Clone, Debug, PartialEq)]
pub enum Declared {
    Float {
        key: String,
        default: f32,
        min: f32,
        max: f32,
    },
    Color {
        key: String,
        default: [f32; 3],
    },
}

impl Declared {
    pub fn key(&self) -> &str {
        match self {
            Declared::Float { key, .. } | Declared::Color { key, .. } => key,
        }
    }

    fn toml(&self) -> String {
        match self {
            Declared::Float {
                key,
                default,
                min,
                max,
            } => format!(
                "{{ key = \"{key}\", default = {default:?}, min = {min:?}, max = {max:?} }}"
            ),
            Declared::Color { key, default: c } => {
                format!(
                    "{{ key = \"{key}\", color = [{:?}, {:?}, {:?}] }}",
                    c[0], c[1], c[2]
                )
            }
        }
    }
}

fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

/// Most passes per iteration a user filter may declare.
pub const MAX_PASSES: u32 = 4;

/// Reads, compiles (every path) and registers the user filter at `file`,
/// written in the style as `written`, with its declared parameters and
/// passes per iteration (each pass its own pipeline, NPR_SUBPASS set).
pub fn load(
    file: &Path,
    written: &str,
    declared: &[Declared],
    passes: u32,
) -> Result<&'static FilterSpec, UserError> {
    let source = crate::limits::read_text_capped(file, "a GLSL filter")
        .map_err(|e| UserError::plain(format!("{}: {e}", file.display())))?;
    let slots: usize = declared
        .iter()
        .map(|d| match d {
            Declared::Float { .. } => 1,
            Declared::Color { .. } => 3,
        })
        .sum();
    if slots > MAX_SLOTS {
        return Err(UserError::plain(format!(
            "{} parameter slots declared; a filter has {MAX_SLOTS} (a colour takes 3)",
            slots
        )));
    }
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (written, &source, format!("{declared:?}"), passes).hash(&mut h);
    let key = h.finish();
    {
        let specs = SPECS.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = specs.as_ref().and_then(|m| m.get(&key)) {
            return Ok(s);
        }
    }
    let stem = file
        .file_stem()
        .map_or("user".into(), |s| s.to_string_lossy().into_owned());
    let stem: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    // Unique per content: a chain keeps pipelines by filter name.
    let name = format!("{stem}@{:08x}", key as u32);
    let sampling = source.contains("#define NPR_SAMPLE");
    let pointwise = source.contains("#define NPR_POINTWISE");
    if passes > 1 && !sampling {
        return Err(UserError::plain(format!(
            "passes = {passes} needs a sampling filter (`#define NPR_SAMPLE` and filter_sample): a 3x3 body has one pass"
        )));
    }
    let loops = has_loop(&source);
    if let Some(line) = extension_line(&source) {
        return Err(UserError {
            file: Some((written.to_string(), line)),
            message: "#extension: a user filter gets npr-ar's extensions and may not enable others"
                .into(),
        });
    }
    let compiled = compile(&name, written, &source, loops)?;
    if let Some((path, bytes)) = compiled.iter().find(|(_, b)| b.len() > MAX_MODULE_BYTES) {
        return Err(UserError::plain(format!(
            "{written}: compiles to {} KiB of SPIR-V on the {path} path, over the {} KiB a \
             user filter may take (the driver's compile time grows faster than the size: \
             700 taps written out took it 9 s, 3000 taps 2.5 minutes); loop over the taps instead",
            bytes.len() >> 10,
            MAX_MODULE_BYTES >> 10
        )));
    }
    let params: Vec<ParamSpec> = declared
        .iter()
        .map(|d| match d {
            Declared::Float {
                key,
                default,
                min,
                max,
            } => ParamSpec {
                key: leak(key.clone()),
                kind: ParamKind::Float {
                    default: *default,
                    min: *min,
                    max: *max,
                },
                doc: "declared by the style",
            },
            Declared::Color { key, default } => ParamSpec {
                key: leak(key.clone()),
                kind: ParamKind::Color(ColorDefault::Fixed(*default)),
                doc: "declared by the style",
            },
        })
        .collect();
    let decl = format!(
        "[{}]",
        declared
            .iter()
            .map(Declared::toml)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let user: &'static UserFilter = Box::leak(Box::new(UserFilter {
        path: written.to_string(),
        file: file.to_path_buf(),
        declaration: decl,
        passes,
        loops,
    }));
    let spec: &'static FilterSpec = Box::leak(Box::new(FilterSpec {
        name: leak(name),
        summary: "a user GLSL filter",
        params: Box::leak(params.into_boxed_slice()),
        sampling,
        pointwise,
        subpasses: passes,
        user: Some(user),
        ..BODY_SPEC
    }));
    {
        let mut m = MODULES.lock().unwrap_or_else(|e| e.into_inner());
        let m = m.get_or_insert_with(HashMap::new);
        for (path, bytes) in compiled {
            m.insert(
                format!("{}.{path}", spec.name),
                Box::leak(bytes.into_boxed_slice()),
            );
        }
    }
    let mut specs = SPECS.lock().unwrap_or_else(|e| e.into_inner());
    specs.get_or_insert_with(HashMap::new).insert(key, spec);
    Ok(spec)
}

/// The requested include among the embedded ones (by its last components).
fn embedded(requested: &str) -> Option<(&'static str, &'static str)> {
    let file = Path::new(requested).file_name()?.to_str()?;
    EMBEDDED
        .iter()
        .find(|(n, _)| n.ends_with(&format!("/{file}")))
        .copied()
}

/// The hidden first argument that makes the binary the compiler child.
pub const CHILD_ARG: &str = "__compile-user-filter";
/// The child's address space: O0 compiles of user filters take about
/// 0.2 GiB (a Lab 3x3 body, fused: 229 MB peak for the whole run).
const CHILD_MEMORY: u64 = 1 << 30;
/// The child's CPU seconds, and the wall time it gets before it is killed.
const CHILD_CPU_S: u64 = 30;
const CHILD_WALL: Duration = Duration::from_secs(60);
/// Most bytes of SPIR-V a user filter's module may have (unoptimized).
/// Filters here take 2-30 KiB; 700 taps written out 120 KiB.
const MAX_MODULE_BYTES: usize = 128 << 10;
/// Most bytes of SPIR-V the child may hand back (all paths together).
const CHILD_OUTPUT: u64 = 64 << 20;

static CHILD_EXE: OnceLock<PathBuf> = OnceLock::new();

/// From now on user filters compile in a child process of `exe` (npr-ar
/// itself, which answers [`CHILD_ARG`] with [`child_main`]) under memory
/// and time limits: a hostile filter can make glslang expand macros
/// without end. Without it (library use) they compile in this process.
pub fn compile_in_child(exe: PathBuf) {
    let _ = CHILD_EXE.set(exe);
}

/// The compiler child's main, when this process was started as one:
/// source on stdin, modules (or the error) on stdout; the exit code.
pub fn child_main() -> Option<i32> {
    let mut args = std::env::args().skip(1);
    if args.next().as_deref() != Some(CHILD_ARG) {
        return None;
    }
    let (Some(name), Some(written), Some(loops)) = (args.next(), args.next(), args.next()) else {
        return Some(3);
    };
    if crate::sandbox::limit_this_process(CHILD_MEMORY, CHILD_CPU_S).is_err() {
        return Some(3);
    }
    let mut source = String::new();
    if std::io::stdin()
        .take(crate::limits::MAX_TEXT_BYTES)
        .read_to_string(&mut source)
        .is_err()
    {
        return Some(3);
    }
    let mut out = Vec::new();
    let code = match compile_all(&name, &written, &source, loops == "1") {
        Ok(modules) => {
            out.extend_from_slice(b"OK");
            for (_, bytes) in modules {
                out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
                out.extend_from_slice(&bytes);
            }
            0
        }
        Err(e) => {
            out.extend_from_slice(b"ER");
            let line = e.file.map_or(0, |(_, l)| l as u32);
            out.extend_from_slice(&line.to_le_bytes());
            out.extend_from_slice(e.message.as_bytes());
            2
        }
    };
    let mut stdout = std::io::stdout().lock();
    if stdout.write_all(&out).and_then(|_| stdout.flush()).is_err() {
        return Some(3);
    }
    Some(code)
}

fn compile(
    name: &str,
    written: &str,
    source: &str,
    loops: bool,
) -> Result<Vec<(&'static str, Vec<u8>)>, UserError> {
    match CHILD_EXE.get() {
        Some(exe) => compile_apart(exe, name, written, source, loops),
        None => compile_all(name, written, source, loops),
    }
}

/// [`compile_all`] in a child process under limits (see [`compile_in_child`]).
fn compile_apart(
    exe: &Path,
    name: &str,
    written: &str,
    source: &str,
    loops: bool,
) -> Result<Vec<(&'static str, Vec<u8>)>, UserError> {
    let failed = |what: String| UserError::plain(format!("{written}: {what}"));
    let mut child = std::process::Command::new(exe)
        .args([CHILD_ARG, name, written, if loops { "1" } else { "0" }])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .map_err(|e| failed(format!("cannot start the GLSL compiler process: {e}")))?;
    // Both ends at once: either could fill its pipe.
    let mut stdin = child.stdin.take().expect("piped");
    let text = source.as_bytes().to_vec();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&text);
    });
    let mut stdout = child.stdout.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut out = Vec::new();
        let _ = (&mut stdout).take(CHILD_OUTPUT + 1).read_to_end(&mut out);
        out
    });
    let started = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if started.elapsed() < CHILD_WALL => {
                std::thread::sleep(Duration::from_millis(5))
            }
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                let _ = writer.join();
                let _ = reader.join();
                return Err(failed(format!(
                    "compiling took over {} s (a filter must compile within that)",
                    CHILD_WALL.as_secs()
                )));
            }
        }
    };
    let _ = writer.join();
    let out = reader.join().unwrap_or_default();
    let code = status.code();
    let parsed = match (code, out.get(..2)) {
        (Some(0), Some(b"OK")) => parse_modules(&out[2..]),
        (Some(2), Some(b"ER")) if out.len() >= 6 => {
            let line = u32::from_le_bytes(out[2..6].try_into().expect("4 bytes")) as usize;
            let message = String::from_utf8_lossy(&out[6..]).into_owned();
            return Err(UserError {
                file: (line > 0).then(|| (written.to_string(), line)),
                message,
            });
        }
        _ => None,
    };
    parsed.ok_or_else(|| {
        failed(format!(
            "the GLSL compiler stopped ({}): over its {} GiB of memory or {} s of CPU, or it crashed",
            match code {
                Some(c) => format!("exit code {c}"),
                None => "killed by a signal".into(),
            },
            CHILD_MEMORY >> 30,
            CHILD_CPU_S
        ))
    })
}

/// The child's modules, one per path in [`PATHS`] order, each length-prefixed.
fn parse_modules(mut data: &[u8]) -> Option<Vec<(&'static str, Vec<u8>)>> {
    if data.len() as u64 > CHILD_OUTPUT {
        return None;
    }
    let mut out = Vec::new();
    for (path, _) in PATHS {
        let n = u32::from_le_bytes(data.get(..4)?.try_into().ok()?) as usize;
        let bytes = data.get(4..4 + n)?.to_vec();
        data = &data[4 + n..];
        out.push((*path, bytes));
    }
    data.is_empty().then_some(out)
}

/// The line of the first `#extension` directive in `source`, if any.
fn extension_line(source: &str) -> Option<usize> {
    source
        .lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix('#')
                .is_some_and(|d| d.trim_start().starts_with("extension"))
        })
        .map(|i| i + 1)
}

/// Whether GLSL source has a `for`, `while` or `do` outside comments (in a
/// macro too): conservative, as a loop the compiler unrolls is counted.
fn has_loop(source: &str) -> bool {
    let mut code = String::with_capacity(source.len());
    let mut rest = source;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("//") {
            rest = r.find('\n').map_or("", |i| &r[i..]);
        } else if let Some(r) = rest.strip_prefix("/*") {
            rest = r.find("*/").map_or("", |i| &r[i + 2..]);
        } else {
            let c = rest.chars().next().unwrap_or(' ');
            code.push(c);
            rest = &rest[c.len_utf8()..];
            continue;
        }
        // A comment separates words.
        code.push(' ');
    }
    code.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .any(|w| matches!(w, "for" | "while" | "do"))
}

fn compile_all(
    name: &str,
    written: &str,
    source: &str,
    loops: bool,
) -> Result<Vec<(&'static str, Vec<u8>)>, UserError> {
    let compiler = shaderc::Compiler::new()
        .map_err(|e| UserError::plain(format!("shaderc could not start: {e}")))?;
    let mut out = Vec::new();
    for (path, kind) in PATHS {
        let mut options = shaderc::CompileOptions::new()
            .map_err(|e| UserError::plain(format!("shaderc options: {e}")))?;
        options.set_target_env(
            shaderc::TargetEnv::Vulkan,
            shaderc::EnvVersion::Vulkan1_3 as u32,
        );
        // Unoptimized: spirv-opt took a Lab 3x3 body 64 s and 13 GB (its
        // fused pair inlines 308 copies), the driver optimizes anyway, and
        // lavapipe ran the result as fast (8.6-12.8 against 10.3-12.9 ms).
        options.set_optimization_level(shaderc::OptimizationLevel::Zero);
        let user_name = written.to_string();
        let user_source = source.to_string();
        options.set_include_callback(move |requested, _ty, _requester, depth| {
            if depth > 8 {
                return Err("includes nested too deeply".into());
            }
            if requested == "<user>" {
                return Ok(shaderc::ResolvedInclude {
                    resolved_name: user_name.clone(),
                    content: user_source.clone(),
                });
            }
            match embedded(requested) {
                Some((n, content)) => Ok(shaderc::ResolvedInclude {
                    resolved_name: format!("npr-ar/glsl/{n}"),
                    content: content.to_string(),
                }),
                None => Err(format!(
                    "\"{requested}\": a user filter may include only npr-ar's GLSL \
                     (filter_api.glsl, color.glsl, tensor.glsl)"
                )),
            }
        });
        let rows = if loops {
            "#ifndef NPR_ROWS\n#define NPR_ROWS 1\n#endif\n"
        } else {
            ""
        };
        // Loop attributes only after the user's code: `[[unroll]]` there
        // is an error, as a forced unroll of a million steps took the
        // driver 20 GiB (it may not enable extensions itself).
        let root = format!(
            "#version 450\n#extension GL_GOOGLE_include_directive : require\n\
             #include \"include/filter_api.glsl\"\n#include \"<user>\"\n{rows}\
             #extension GL_EXT_control_flow_attributes : require\n\
             #include \"paths/{path}.glsl\"\n"
        );
        let words = compiler
            .compile_into_spirv(
                &root,
                *kind,
                &format!("<{name}.{path}>"),
                "main",
                Some(&options),
            )
            .map_err(|e| match e {
                // glslang's allocation failing (the child's memory cap).
                shaderc::Error::InternalError(_) => UserError::plain(format!(
                    "{written}: the GLSL compiler failed inside (out of its {} GiB of memory?)",
                    CHILD_MEMORY >> 30
                )),
                e => located(&e.to_string(), written),
            })?;
        out.push((*path, words.as_binary_u8().to_vec()));
    }
    Ok(out)
}

/// The first `FILE:LINE: message` of shaderc's report that names the
/// user's file, else the report's first line.
fn located(report: &str, written: &str) -> UserError {
    let prefix = format!("{written}:");
    for l in report.lines() {
        if let Some(rest) = l.strip_prefix(&prefix) {
            let mut parts = rest.splitn(2, ':');
            if let (Some(n), Some(msg)) = (parts.next(), parts.next()) {
                if let Ok(line) = n.trim().parse::<usize>() {
                    return UserError {
                        file: Some((written.to_string(), line)),
                        message: crate::limits::clip(msg.trim(), 300),
                    };
                }
            }
        }
    }
    let first = report.lines().next().unwrap_or("compile error");
    UserError::plain(format!(
        "{written}: {}",
        crate::limits::clip(first.trim(), 300)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loops_are_found_outside_comments() {
        assert!(has_loop("void f() { for (int i = 0; i < 9; i++) {} }"));
        assert!(has_loop("while(x) {}"));
        assert!(has_loop("do { } while (false);"));
        assert!(has_loop("#define EACH for\n"));
        assert!(!has_loop(
            "// for each pixel\nvec4 forward; /* while */ float doit;"
        ));
        assert!(!has_loop("vec4 f(vec4 c) { return c; } /* unterminated"));
        assert!(!has_loop(""));
    }

    #[test]
    fn only_embedded_includes_resolve() {
        assert!(embedded("include/color.glsl").is_some());
        assert!(embedded("../include/tensor.glsl").is_some());
        assert!(embedded("/etc/passwd").is_none());
        assert!(embedded("secret.glsl").is_none());
    }

    #[test]
    fn paths_stay_inside_the_style_folder() {
        let d = std::env::temp_dir().join(format!("npr-user-{}", std::process::id()));
        std::fs::create_dir_all(d.join("shaders")).unwrap();
        std::fs::write(d.join("shaders/a.glsl"), "x").unwrap();
        assert!(resolve(&d, "shaders/a.glsl").is_ok());
        for bad in ["../a.glsl", "/etc/passwd", "shaders/../../a.glsl", ""] {
            assert!(resolve(&d, bad).is_err(), "{bad}");
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink("/etc/hostname", d.join("shaders/out.glsl")).unwrap();
            let e = resolve(&d, "shaders/out.glsl").unwrap_err();
            assert!(
                e.message.contains("out of the style's folder"),
                "{}",
                e.message
            );
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
