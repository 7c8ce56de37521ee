// CUDA emulation (see cuda_runtime.h): the few cuBLAS calls of the CUDA
// backend (column-major single-precision GEMM, GEMV and dot with host
// scalars), as plain loops on the CPU. Accumulation is in float, in index
// order, as a reference; cuBLAS's own order differs only by rounding.
#pragma once

#include <cstddef>

#include "cuda_runtime.h"

typedef enum { CUBLAS_STATUS_SUCCESS = 0, CUBLAS_STATUS_NOT_INITIALIZED = 1 } cublasStatus_t;
typedef enum { CUBLAS_OP_N = 0, CUBLAS_OP_T = 1 } cublasOperation_t;
typedef enum { CUBLAS_DEFAULT_MATH = 0, CUBLAS_PEDANTIC_MATH = 2 } cublasMath_t;
struct cublasContext {};
typedef cublasContext* cublasHandle_t;

inline cublasStatus_t cublasCreate(cublasHandle_t* h) {
  *h = new cublasContext;
  return CUBLAS_STATUS_SUCCESS;
}
inline cublasStatus_t cublasDestroy(cublasHandle_t h) {
  delete h;
  return CUBLAS_STATUS_SUCCESS;
}
inline cublasStatus_t cublasSetMathMode(cublasHandle_t, cublasMath_t) { return CUBLAS_STATUS_SUCCESS; }
inline const char* cublasGetStatusString(cublasStatus_t s) { return s == CUBLAS_STATUS_SUCCESS ? "success" : "error"; }

namespace carf::emu {
// Element (i, j) of op(X) for a column-major X with leading dimension ld.
inline float OpAt(const float* x, int ld, cublasOperation_t op, int i, int j) {
  return op == CUBLAS_OP_N ? x[i + static_cast<size_t>(j) * ld] : x[j + static_cast<size_t>(i) * ld];
}
}  // namespace carf::emu

// C (m x n) = alpha op(A) op(B) + beta C; beta 0 ignores C's old values (as cuBLAS).
inline cublasStatus_t cublasSgemm(cublasHandle_t, cublasOperation_t ta, cublasOperation_t tb, int m, int n, int k,
                                  const float* alpha, const float* a, int lda, const float* b, int ldb,
                                  const float* beta, float* c, int ldc) {
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < m; ++i) {
      float acc = 0;
      for (int l = 0; l < k; ++l) acc += ::carf::emu::OpAt(a, lda, ta, i, l) * ::carf::emu::OpAt(b, ldb, tb, l, j);
      float& out = c[i + static_cast<size_t>(j) * ldc];
      out = *alpha * acc + (*beta == 0.0f ? 0.0f : *beta * out);
    }
  }
  return CUBLAS_STATUS_SUCCESS;
}

// y = alpha op(A) x + beta y for a column-major m x n A.
inline cublasStatus_t cublasSgemv(cublasHandle_t, cublasOperation_t t, int m, int n, const float* alpha,
                                  const float* a, int lda, const float* x, int incx, const float* beta, float* y,
                                  int incy) {
  const int rows = t == CUBLAS_OP_N ? m : n, cols = t == CUBLAS_OP_N ? n : m;
  for (int i = 0; i < rows; ++i) {
    float acc = 0;
    for (int l = 0; l < cols; ++l) acc += ::carf::emu::OpAt(a, lda, t, i, l) * x[static_cast<size_t>(l) * incx];
    float& out = y[static_cast<size_t>(i) * incy];
    out = *alpha * acc + (*beta == 0.0f ? 0.0f : *beta * out);
  }
  return CUBLAS_STATUS_SUCCESS;
}
