//! The README's option tables agree with `--help` (issue 9), for every binary (`cooker`,
//! `player`, `shadelab`) and every subcommand their `--help` lists:
//!
//! - each command with options of its own has a README section headed with the command in
//!   backticks (`` ### `player render` ``) holding a `| option | meaning |` table;
//! - every `--option` a table row names is in that command's `--help`, and every long option
//!   of `--help` (but `--help` and `--version`) is in the table;
//! - every option of `--help` has a description, and `--size` shows its format, `<WxH>`;
//! - `player --help` lists the window keys of the README's `| key | action |` table.
//!
//! The test reads both sides, so it holds for options added later. `player` and `cooker`
//! are found beside this test's executable (`cargo test --workspace` builds them); outside
//! CI a missing one is skipped with a message.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::Command;

/// The workspace's README.
fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap()
}

/// A binary of the workspace: `shadelab` from cargo, the others from the same target folder.
fn binary(name: &str) -> Option<PathBuf> {
    if name == "shadelab" {
        return Some(PathBuf::from(env!("CARGO_BIN_EXE_shadelab")));
    }
    let exe = format!("{name}{}", std::env::consts::EXE_SUFFIX);
    let found = PathBuf::from(env!("CARGO_BIN_EXE_shadelab")).with_file_name(exe);
    if found.is_file() {
        return Some(found);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{} is missing; CI builds the workspace",
        found.display()
    );
    eprintln!(
        "skipped {name}: no {} (cargo build --release --workspace)",
        found.display()
    );
    None
}

/// `--help` of `words` (binary, then subcommand).
fn help(bin: &PathBuf, sub: Option<&str>) -> String {
    let o = Command::new(bin).args(sub).arg("--help").output().unwrap();
    assert!(
        o.status.success(),
        "{} {sub:?} --help failed",
        bin.display()
    );
    String::from_utf8(o.stdout).unwrap()
}

/// The README's `| option | meaning |` tables, by command ("player render"): the long options
/// each names.
fn readme_tables(readme: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut command: Option<String> = None;
    let mut in_table = false;
    for line in readme.lines() {
        if line.starts_with('#') {
            in_table = false;
            command = line
                .strip_prefix("### `")
                .and_then(|h| h.split_once('`'))
                .map(|(c, _)| c.to_string());
            continue;
        }
        let Some(cmd) = &command else { continue };
        // `\|` inside a cell (`--backend vulkan\|gl`) is not a cell border.
        let unescaped = line.replace("\\|", "/");
        let cells: Vec<&str> = unescaped.split('|').map(str::trim).collect();
        if cells.len() >= 3 && cells[1] == "option" && cells[2] == "meaning" {
            in_table = true;
            out.entry(cmd.clone()).or_default();
            continue;
        }
        if !line.starts_with('|') {
            in_table = false;
            continue;
        }
        if in_table && !cells[1].starts_with("---") {
            out.get_mut(cmd).unwrap().extend(long_options(cells[1]));
        }
    }
    out
}

/// Every `--name` in `text`.
fn long_options(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("--") {
        let name: String = rest[i + 2..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if name.starts_with(|c: char| c.is_ascii_lowercase()) {
            out.push(format!("--{name}"));
        }
        rest = &rest[i + 2 + name.len()..];
    }
    out
}

/// One option of a `--help`: its long name, the rest of its line, and its description.
struct HelpOption {
    long: String,
    line: String,
    description: String,
}

/// The options of a clap `--help` (short or long form).
fn help_options(help: &str) -> Vec<HelpOption> {
    let lines: Vec<&str> = help.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        if !line.starts_with("  ") || !t.starts_with('-') {
            continue;
        }
        // "-j, --jobs <N>", "--json  Print one …".
        let Some(at) = t.find("--") else { continue };
        if at > 4 {
            continue;
        }
        let long = long_options(&t[at..])
            .into_iter()
            .next()
            .unwrap_or_default();
        let indent = line.len() - t.len();
        let same_line = t.split_once("  ").map(|(_, d)| d.trim()).unwrap_or("");
        let description = if !same_line.is_empty() {
            same_line.to_string()
        } else {
            // Long help: the description follows, indented deeper.
            lines[i + 1..]
                .iter()
                .take_while(|l| {
                    let lt = l.trim_start();
                    !lt.is_empty() && l.len() - lt.len() > indent
                })
                .map(|l| l.trim())
                .collect::<Vec<_>>()
                .join(" ")
        };
        out.push(HelpOption {
            long,
            line: t.to_string(),
            description,
        });
    }
    out
}

/// The subcommands a `--help` lists under "Commands:" (but `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| l.trim() != "Commands:")
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn readme_option_tables_agree_with_help() {
    let readme = readme();
    let tables = readme_tables(&readme);
    let mut problems = Vec::new();
    let mut checked = Vec::new();
    for bin_name in ["cooker", "player", "shadelab"] {
        let Some(bin) = binary(bin_name) else {
            continue;
        };
        let top = help(&bin, None);
        let mut commands: Vec<(String, String)> = vec![(bin_name.to_string(), top.clone())];
        for sub in subcommands(&top) {
            commands.push((format!("{bin_name} {sub}"), help(&bin, Some(&sub))));
        }
        for (command, text) in commands {
            let options = help_options(&text);
            let own: BTreeSet<String> = options
                .iter()
                .map(|o| o.long.clone())
                .filter(|l| l != "--help" && l != "--version")
                .collect();
            for o in &options {
                if o.description.is_empty() {
                    problems.push(format!("{command} --help: {} has no description", o.line));
                }
                if o.long == "--size" && !o.line.contains("<WxH>") {
                    problems.push(format!("{command} --help: {} does not show <WxH>", o.line));
                }
            }
            let Some(table) = tables.get(&command) else {
                if !own.is_empty() {
                    problems.push(format!(
                        "README: no `| option | meaning |` table under ### `{command}` for {own:?}"
                    ));
                }
                continue;
            };
            checked.push(command.clone());
            for o in own.difference(table) {
                problems.push(format!(
                    "{command}: {o} is in --help but not in the README's table"
                ));
            }
            for o in table.difference(&own) {
                problems.push(format!(
                    "{command}: {o} is in the README's table but not in --help"
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert!(
        checked.iter().any(|c| c == "player render"),
        "checked {checked:?}"
    );
}

#[test]
fn player_help_lists_the_window_keys() {
    let Some(player) = binary("player") else {
        return;
    };
    let help = help(&player, None);
    let readme = readme();
    let keys: Vec<&str> = readme
        .lines()
        .skip_while(|l| !l.starts_with("| key | action |"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .filter_map(|l| l.split('|').nth(1).map(str::trim))
        .collect();
    assert!(keys.len() >= 6, "the README's key table: {keys:?}");
    for key in keys {
        assert!(help.contains(key), "{key:?} not in player --help:\n{help}");
    }
}

#[test]
fn the_parsers_read_tables_and_help() {
    let t = readme_tables(
        "### `a b`\n\n| option | meaning |\n|---|---|\n| `-j`, `--jobs N` | x |\n| `--b vulkan\\|gl` | x |\n| `--x`, `--y-z` | see `--not-this`? |\n\n### `c`\ntext --no\n",
    );
    assert_eq!(
        t["a b"],
        ["--jobs", "--b", "--x", "--y-z"].map(String::from).into()
    );
    assert!(!t.contains_key("c"));
    let h = help_options(
        "Options:\n  -j, --jobs <N>\n          Worker threads\n\n      --out <OUT>\n          \n\n  -h, --help     Print help\n",
    );
    let got: Vec<(&str, &str)> = h
        .iter()
        .map(|o| (o.long.as_str(), o.description.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            ("--jobs", "Worker threads"),
            ("--out", ""),
            ("--help", "Print help")
        ]
    );
    assert_eq!(
        subcommands("Commands:\n  build  Cook\n  help   Print\n\nOptions:\n"),
        ["build"]
    );
}
