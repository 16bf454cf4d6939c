//! Every example a newcomer is shown runs as written: the examples of every `drift … --help`
//! and the `drift` commands of the READMEs' shell blocks, each through `sh` (globs, line
//! continuations and comments as a shell reads them) with the built `drift` first on `PATH`,
//! in a scratch folder that sees the repository's `scenarios/` and `suites/`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The subcommands whose help is read.
const SUBCOMMANDS: [&str; 6] = ["run", "check", "equilibria", "sweep", "bench", "identify"];

/// The READMEs whose ```sh blocks are read, relative to the repository root.
const READMES: [&str; 3] = ["README.md", "suites/README.md", "scenarios/README.md"];

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn drift(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_drift"))
        .args(args)
        .output()
        .unwrap()
}

/// The examples of a help text: the rest of an `Example: ` line, and the lines starting with
/// `drift ` after an `Examples:` line, each joined with the lines its trailing `\` continues
/// onto.
fn help_examples(help: &str) -> Vec<String> {
    let mut examples = Vec::new();
    let mut in_examples = false;
    let mut lines = help.lines().map(str::trim);
    while let Some(line) = lines.next() {
        let command = if let Some(rest) = line.strip_prefix("Example: ") {
            Some(rest)
        } else if line == "Examples:" {
            in_examples = true;
            None
        } else if in_examples && (line.starts_with("drift ") || line == "drift") {
            Some(line)
        } else {
            None
        };
        let Some(command) = command else { continue };
        let mut full = command.to_owned();
        while full.ends_with('\\') {
            full.pop();
            full.push_str(lines.next().unwrap_or_default());
        }
        examples.push(full);
    }
    examples
}

/// The `drift` commands of a Markdown file's ```sh blocks (with their comments).
fn readme_examples(markdown: &str) -> Vec<String> {
    let mut examples = Vec::new();
    let mut in_sh = false;
    for line in markdown.lines() {
        if line.starts_with("```") {
            in_sh = line == "```sh";
        } else if in_sh && (line == "drift" || line.starts_with("drift ")) {
            examples.push(line.to_owned());
        }
    }
    examples
}

/// Every example, each once, with where it was found.
fn all_examples() -> Vec<(String, String)> {
    let mut seen = BTreeSet::new();
    let mut out = Vec::new();
    for cmd in SUBCOMMANDS {
        let o = drift(&[cmd, "--help"]);
        assert!(o.status.success(), "drift {cmd} --help");
        let help = String::from_utf8(o.stdout).unwrap();
        let examples = help_examples(&help);
        assert!(
            !examples.is_empty(),
            "no example in drift {cmd} --help:\n{help}"
        );
        for e in examples {
            assert!(
                e.starts_with(&format!("drift {cmd}")),
                "{e} in drift {cmd} --help"
            );
            if seen.insert(e.clone()) {
                out.push((format!("drift {cmd} --help"), e));
            }
        }
    }
    for readme in READMES {
        let text = std::fs::read_to_string(repo().join(readme)).unwrap();
        for e in readme_examples(&text) {
            if seen.insert(e.clone()) {
                out.push((readme.to_owned(), e));
            }
        }
    }
    out
}

/// A scratch folder with links to the repository's scenarios and suites.
fn scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for folder in ["scenarios", "suites"] {
        std::os::unix::fs::symlink(repo().join(folder), dir.path().join(folder)).unwrap();
    }
    dir
}

/// Runs `example` through `sh` in `dir` with the built `drift` first on `PATH`.
fn run(dir: &Path, example: &str) -> Output {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_drift"));
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut dirs = vec![bin.parent().unwrap().to_path_buf()];
    dirs.extend(std::env::split_paths(&path));
    Command::new("sh")
        .args(["-c", example])
        .current_dir(dir)
        .env("PATH", std::env::join_paths(dirs).unwrap())
        .output()
        .unwrap()
}

/// What "something sensible" is for each command: exit 0 and its output, except a suite run
/// without `--no-fail`, which exits 1 when a run fails (today's controller fails cases) and
/// still writes the whole report.
fn check_sensible(dir: &Path, example: &str, o: &Output) {
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    let context = format!("`{example}`: exit {:?}\n{out}\n{err}", o.status.code());
    let command = example.split_whitespace().nth(1).unwrap_or("");
    match command {
        "bench" => {
            let ok = if example.contains("--no-fail") {
                &[0][..]
            } else {
                &[0, 1][..]
            };
            assert!(
                o.status.code().is_some_and(|c| ok.contains(&c)),
                "{context}"
            );
            let wrote = out
                .lines()
                .find_map(|l| l.split_once("wrote ").map(|(_, r)| r))
                .and_then(|r| r.split(':').next())
                .unwrap_or_else(|| panic!("no `wrote` line: {context}"));
            for file in drift::sim::bench::report::FILES {
                assert!(
                    dir.join(wrote).join(file).is_file(),
                    "{wrote}/{file}: {context}"
                );
            }
        }
        _ => assert_eq!(o.status.code(), Some(0), "{context}"),
    }
    match command {
        "run" => assert!(
            out.contains("β settling") && out.contains("wrote "),
            "{context}"
        ),
        "check" => assert!(out.lines().all(|l| l.ends_with(": ok")), "{context}"),
        "equilibria" if example.contains("--table") => {
            assert!(out.starts_with("wrote "), "{context}");
        }
        "equilibria" => assert!(out.contains("equilibri"), "{context}"),
        "sweep" => {
            // Sensible: at least one variant holds the drift.
            let succeeded = out
                .lines()
                .find_map(|l| l.strip_prefix("succeeded"))
                .and_then(|r| r.split('/').next())
                .and_then(|n| n.trim().parse::<usize>().ok())
                .unwrap_or_else(|| panic!("no success count: {context}"));
            assert!(succeeded > 0, "no variant succeeds: {context}");
        }
        "bench" => {}
        "identify" => assert!(
            out.contains("95 % interval") && out.contains("wrote "),
            "{context}"
        ),
        other => panic!("an example of an unknown command `{other}`: {context}"),
    }
}

#[test]
fn every_example_of_every_help_and_readme_runs_as_written() {
    let examples = all_examples();
    // The help texts alone have 11; the READMEs add theirs.
    assert!(examples.len() >= 11, "{examples:?}");
    for (source, example) in &examples {
        let dir = scratch();
        if example.starts_with("drift identify") {
            // What the help says to run first: the manoeuvre's log.
            let o = run(
                dir.path(),
                "drift run scenarios/rc10_excite.toml --out runs/rc10_excite",
            );
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        let o = run(dir.path(), example);
        check_sensible(dir.path(), example, &o);
        eprintln!("ok: {example}  ({source})");
    }
}

#[test]
fn examples_are_found_in_help_and_markdown() {
    let help = "Usage: drift sweep\n\nExamples:\n  drift sweep a.toml --grid x=1 \\\n      \
                --seeds 2\n  drift sweep b.toml\n      a description line\n";
    assert_eq!(
        help_examples(help),
        [
            "drift sweep a.toml --grid x=1 --seeds 2",
            "drift sweep b.toml"
        ]
    );
    assert_eq!(
        help_examples("Run it.\n\nExample: drift run x.toml\n\nUsage: drift run <X>\n"),
        ["drift run x.toml"]
    );
    let md =
        "```sh\ndrift bench   # full\ncargo run\n```\ndrift run no.toml\n```text\ndrift x\n```\n";
    assert_eq!(readme_examples(md), ["drift bench   # full"]);
}
