#!/usr/bin/env bash
# docs/render_hashes.sh REPO_DIR BIN_DIR OUT_DIR: cooks REPO_DIR/assets with BIN_DIR/cooker and renders every
# bundled scene with every technique (two cameras, two times, one non-default precision setting
# per deferred technique) at 320x180 with BIN_DIR/player; prints "sha256  name" lines, sorted.
# A restructuring that must not change behaviour is checked by running it before and after
# (cargo build --release --workspace; docs/render_hashes.sh . target/release /tmp/h > before.txt)
# and diffing the two lists: every pack and image must hash the same.
set -euo pipefail
repo=$1; bin=$2; out=$3
rm -rf "$out"; mkdir -p "$out/cache" "$out/img"
"$bin/cooker" build "$repo/assets" --out "$out/cache" --quiet >/dev/null
cd "$repo"
for pack in "$out"/cache/*.pack; do
  scene=$(basename "$pack" | sed 's/-[0-9a-f]*\.pack$//')
  for t in forward deferred-shading deferred-lighting inferred-lighting clustered-forward tiled-deferred; do
    for cam in 0 1; do for time in 0 1.5; do
      "$bin/player" render "$pack" --renderer $t --camera $cam --time $time --size 320x180 --out "$out/img/$scene-$t-c$cam-t$time.png" >/dev/null 2>&1 || echo "FAILED $scene $t c$cam t$time" >> "$out/failures.txt"
    done; done
  done
  "$bin/player" render "$pack" --renderer deferred-shading --gbuffer-normals rgba8 --size 320x180 --out "$out/img/$scene-ds-rgba8.png" >/dev/null 2>&1 || true
  "$bin/player" render "$pack" --renderer deferred-lighting --light-buffers rgba32f --size 320x180 --out "$out/img/$scene-dl-rgba32f.png" >/dev/null 2>&1 || true
  "$bin/player" render "$pack" --renderer inferred-lighting --inferred-scale 0.5 --size 320x180 --out "$out/img/$scene-il-0.5.png" >/dev/null 2>&1 || true
  "$bin/player" render "$pack" --renderer clustered-forward --depth-prepass --size 320x180 --out "$out/img/$scene-cf-prepass.png" >/dev/null 2>&1 || true
  "$bin/player" render "$pack" --renderer tiled-deferred --gbuffer-normals rgba8 --size 320x180 --out "$out/img/$scene-td-rgba8.png" >/dev/null 2>&1 || true
done
cd "$out"
for f in cache/*.pack; do echo "$(sha256sum "$f" | cut -c1-16)  pack:$(basename "$f")"; done
for f in img/*.png; do echo "$(sha256sum "$f" | cut -c1-16)  $(basename "$f")"; done
[ -f failures.txt ] && cat failures.txt || true
