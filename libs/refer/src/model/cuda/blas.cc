#include "model/cuda/blas.h"

#include <limits>
#include <vector>

#include "carf/core/error.h"

namespace carf::refer::cuda {

namespace {

void Check(cublasStatus_t status, const char* what) {
  if (status != CUBLAS_STATUS_SUCCESS) ThrowError("cuBLAS: {} failed: {}", what, cublasGetStatusString(status));
}

int AsInt(size_t v) {
  if (v > static_cast<size_t>(std::numeric_limits<int>::max())) ThrowInput("cuBLAS: a dimension of {} is too large", v);
  return static_cast<int>(v);
}

}  // namespace

Blas::Blas() {
  Check(cublasCreate(&handle_), "cublasCreate");
  Check(cublasSetMathMode(handle_, CUBLAS_DEFAULT_MATH), "cublasSetMathMode");
}

Blas::~Blas() {
  if (handle_) cublasDestroy(handle_);
}

void Blas::Gemm(bool trans_a, bool trans_b, size_t m, size_t n, size_t k, float alpha, const float* a, size_t lda,
                const float* b, size_t ldb, float beta, float* c, size_t ldc) {
  if (m == 0 || n == 0) return;
  if (k == 0) {  // an empty sum: C = beta C
    if (beta == 0.0f) {
      for (size_t r = 0; r < m; ++r) CARF_CUDA_CHECK(cudaMemset(c + r * ldc, 0, n * sizeof(float)));
      return;
    }
    CARF_ASSERT(beta == 1.0f);
    return;
  }
  Check(cublasSgemm(handle_, trans_b ? CUBLAS_OP_T : CUBLAS_OP_N, trans_a ? CUBLAS_OP_T : CUBLAS_OP_N, AsInt(n),
                    AsInt(m), AsInt(k), &alpha, b, AsInt(ldb), a, AsInt(lda), &beta, c, AsInt(ldc)),
        "cublasSgemm");
}

void Blas::RowCombination(size_t rows, size_t cols, float alpha, const float* a, size_t lda, const float* x,
                          float beta, float* y) {
  if (cols == 0) return;
  if (rows == 0) {
    if (beta == 0.0f) CARF_CUDA_CHECK(cudaMemset(y, 0, cols * sizeof(float)));
    return;
  }
  // Column-major, A is cols x rows: y = A x.
  Check(cublasSgemv(handle_, CUBLAS_OP_N, AsInt(cols), AsInt(rows), &alpha, a, AsInt(lda), x, 1, &beta, y, 1),
        "cublasSgemv");
}

const float* Blas::Ones(size_t n) {
  if (n > ones_size_) {
    const std::vector<float> ones(n, 1.0f);
    ones_.Upload(ones.data(), n);
    ones_size_ = n;
  }
  return ones_.data();
}

}  // namespace carf::refer::cuda
