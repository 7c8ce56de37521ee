# Sourced by the benchmarks on carf_synth scenes (ablation.sh, bench_ceiling.sh).

# The benchmark scenes' size and pretraining, one definition for every script that shares the scenes.
SYNTH_BENCH_ARGS="--views 24 --width 240 --height 180 --objects 5"
SYNTH_BENCH_PRETRAIN_ARGS="--quick --max-gaussians 30000"

# require_exes WHO BIN EXE...: exit 2 naming the first executable not built.
require_exes() {
  local who="$1" bin="$2" exe
  shift 2
  for exe in "$@"; do
    [[ -x "$bin/$exe" ]] || { echo "$who: $bin/$exe not found; build first" >&2; exit 2; }
  done
}

# prepare_synth_scene BIN SEED DATA WS "SYNTH_ARGS" "PRETRAIN_ARGS": the scene of SEED in DATA and its
# workspace WS (SfM, view pairs, the pseudo masks, pretraining), made once: kept while its Gaussians exist.
prepare_synth_scene() {
  local bin="$1" seed="$2" data="$3" ws="$4" synth_args="$5" pretrain_args="$6"
  [[ -f "$ws/gaussians/point_cloud.ply" ]] && return 0
  echo "== scene $seed: synth, sfm, pairs, masks, pretrain"
  rm -rf "$data" "$ws"
  # shellcheck disable=SC2086
  "$bin/carf_synth" --seed "$seed" --out "$data" $synth_args -q
  "$bin/carf_sfm" --images "$data/images" --workspace "$ws" --single-camera -q
  "$bin/carf_mine_pairs" --workspace "$ws" -q
  "$bin/carf_import_masks" --workspace "$ws" --queries "$data/queries.txt" --masks "$data/masks" -q
  # shellcheck disable=SC2086
  "$bin/carf_pretrain" --workspace "$ws" --test-views "$data/ground_truth/test_views.txt" $pretrain_args -q
}
