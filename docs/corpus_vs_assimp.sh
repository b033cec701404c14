#!/usr/bin/env bash
# Runs `assimp info` (Debian's assimp-utils) and, when it is built, `cooker build` on every .dae
# of the corpus, each with a timeout, and prints one TSV line per file plus the counts.
#
#   docs/corpus_vs_assimp.sh [CORPUS_DIR] [COOKER_BIN]
#
# CORPUS_DIR defaults to ../shared/corpus beside the checkout; COOKER_BIN to
# target/release/cooker (build it with `cargo build --release -p shadelab-cooker`). Packs go to a
# temporary folder that is removed at the end. docs/CORPUS.md records the results.
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
corpus="${1:-$root/../shared/corpus}"
cooker="${2:-$root/target/release/cooker}"
limit="${TIMEOUT_S:-10}"

if [[ ! -d "$corpus" ]]; then
    echo "corpus folder not found: $corpus" >&2
    exit 2
fi
command -v assimp >/dev/null || { echo "assimp not installed (apt-get install -y assimp-utils)" >&2; exit 2; }
have_cooker=0
[[ -x "$cooker" ]] && have_cooker=1

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

# First meaningful line of an error log, tabs and newlines flattened.
first_error() {
    grep -v -E '^\s*$|^[0-9.]+ %$|Launching asset import|Validating postprocessing' "$1" \
        | grep -i -m1 -E 'error|fail|warn|unable|cannot|invalid|malformed|not|panick' \
        | tr '\t' ' ' | cut -c1-160 || true
}

n=0 assimp_ok=0 cooker_ok=0 both=0 only_assimp=0 only_cooker=0
printf 'file\tassimp\tcooker\tassimp_note\tcooker_note\n'
while IFS= read -r -d '' f; do
    rel="${f#"$corpus"/}"
    n=$((n + 1))
    a=fail an=""
    if timeout "$limit" assimp info "$f" >"$tmp/a.log" 2>&1; then
        if grep -q 'Importing file \.\.\. *OK' "$tmp/a.log"; then a=ok; fi
    else
        rc=$?
        [[ $rc -eq 124 ]] && an="timeout ${limit}s"
    fi
    [[ $a == fail && -z $an ]] && an="$(first_error "$tmp/a.log")"
    c=- cn=""
    if [[ $have_cooker == 1 ]]; then
        c=fail
        rm -rf "$tmp/out"
        if timeout "$limit" "$cooker" build "$f" --out "$tmp/out" >"$tmp/c.log" 2>&1; then
            c=ok
        else
            rc=$?
            if [[ $rc -eq 124 ]]; then cn="timeout ${limit}s"
            elif [[ $rc -gt 128 ]]; then cn="killed by signal $((rc - 128))"
            else cn="$(grep -m1 -i -E 'error|fail' "$tmp/c.log" | tr '\t' ' ' | cut -c1-160 || true)"
            fi
        fi
    fi
    [[ $a == ok ]] && assimp_ok=$((assimp_ok + 1))
    [[ $c == ok ]] && cooker_ok=$((cooker_ok + 1))
    [[ $a == ok && $c == ok ]] && both=$((both + 1))
    [[ $a == ok && $c == fail ]] && only_assimp=$((only_assimp + 1))
    [[ $a == fail && $c == ok ]] && only_cooker=$((only_cooker + 1))
    printf '%s\t%s\t%s\t%s\t%s\n' "$rel" "$a" "$c" "$an" "$cn"
done < <(find "$corpus" -type f \( -iname '*.dae' \) -print0 | sort -z)

echo
echo "files: $n"
echo "assimp info ok: $assimp_ok"
if [[ $have_cooker == 1 ]]; then
    echo "cooker build ok: $cooker_ok"
    echo "both ok: $both; assimp only: $only_assimp; cooker only: $only_cooker"
else
    echo "cooker: not built ($cooker); run cargo build --release -p shadelab-cooker"
fi
