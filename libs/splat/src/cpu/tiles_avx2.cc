// The tile kernels compiled for AVX2 (this file alone gets -mavx2 and
// -ffp-contract=off, so results are bit-identical to the baseline build);
// tiles.cc picks them at run time when the CPU has AVX2.
#define CARF_TILE_NAMESPACE avx2
#include "cpu/tile_kernels.h"
#include "cpu/tile_dispatch.h"
