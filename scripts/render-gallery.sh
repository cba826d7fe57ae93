#!/usr/bin/env bash
# Renders every scene in csg-scenes/ (*.ron and *.scad) to docs/gallery/,
# at 320×240 with 4 samples per pixel, for docs/gallery.md.
#
#   scripts/render-gallery.sh          (run from the repository root)
#
# A scene `NAME.ron` becomes docs/gallery/NAME.png and an OpenSCAD model
# `NAME.scad` becomes docs/gallery/NAME-scad.png (bench1 comes in both).
# The images are committed, so each is checked against a size budget.
#
# Environment:
#   RAYCSG     a raycsg binary to use instead of building target/release/raycsg
#   SPP        samples per pixel (default 4)
#   OUT_DIR    where the images go (default docs/gallery)
#
# Needs: cargo (unless RAYCSG is set).
set -euo pipefail

readonly WIDTH=320
readonly HEIGHT=240
readonly SPP="${SPP:-4}"
readonly OUT_DIR="${OUT_DIR:-docs/gallery}"
# The largest image worth committing, in bytes.
readonly MAX_BYTES=$((150 * 1024))

die() {
    echo "render-gallery: $*" >&2
    exit 1
}

[[ -f Cargo.toml && -d csg-scenes ]] || die "run this from the repository root"

if [[ -n "${RAYCSG:-}" ]]; then
    [[ -x "$RAYCSG" ]] || die "RAYCSG='$RAYCSG' is not an executable"
    raycsg="$RAYCSG"
else
    command -v cargo >/dev/null || die "'cargo' not found (or set RAYCSG to a built binary)"
    cargo build --release --quiet
    raycsg=target/release/raycsg
fi

mkdir -p "$OUT_DIR"

shopt -s nullglob
scenes=(csg-scenes/*.ron csg-scenes/*.scad)
((${#scenes[@]} > 0)) || die "no scenes in csg-scenes/"

too_big=()
for scene in "${scenes[@]}"; do
    name="$(basename "$scene")"
    case "$name" in
        *.ron) out="$OUT_DIR/${name%.ron}.png" ;;
        *.scad) out="$OUT_DIR/${name%.scad}-scad.png" ;;
    esac
    # --stats prints "seconds: load .., total T" among its lines.
    stats="$("$raycsg" render "$scene" -o "$out" --width "$WIDTH" --height "$HEIGHT" --spp "$SPP" --stats)" \
        || die "rendering $scene failed"
    seconds="$(sed -n 's/^seconds:.*total \([0-9.]*\).*/\1/p' <<<"$stats")"
    bytes="$(wc -c <"$out")"
    printf '%-34s -> %-34s %6.2f s %4d KB\n' "$scene" "$out" "${seconds:-0}" $(((bytes + 1023) / 1024))
    ((bytes <= MAX_BYTES)) || too_big+=("$out")
done

if ((${#too_big[@]} > 0)); then
    die "over $((MAX_BYTES / 1024)) KB, simplify the scene: ${too_big[*]}"
fi
echo "rendered ${#scenes[@]} scenes into $OUT_DIR/"
