// Row-major products on the device through cuBLAS (internal; CUDA builds).
// The field's matrices are row-major (tensor.h), cuBLAS is column-major: a
// row-major X (r x c) is a column-major X^T, so C = op(A) op(B) is computed
// as C^T = op(B)^T op(A)^T with the operands swapped. Single precision with
// the default FP32 math (no TF32): the parity bounds against the CPU hold
// without tensor-core rounding. Scalars are host values; calls run on the
// default stream, asynchronously.
#pragma once

#include <cublas_v2.h>

#include <cstddef>

#include "carf/core/cuda_memory.h"

namespace carf::refer::cuda {

class Blas {
 public:
  Blas();
  ~Blas();
  Blas(const Blas&) = delete;
  Blas& operator=(const Blas&) = delete;

  // C (m x n, row stride ldc) = alpha op(A) op(B) + beta C; op(A) is m x k,
  // op(B) k x n; lda, ldb the row strides of A and B as stored.
  void Gemm(bool trans_a, bool trans_b, size_t m, size_t n, size_t k, float alpha, const float* a, size_t lda,
            const float* b, size_t ldb, float beta, float* c, size_t ldc);
  // y (cols) = alpha x^T A + beta y: x (rows) weights the rows of a row-major
  // rows x cols A (row stride lda); x of ones gives the column sums.
  void RowCombination(size_t rows, size_t cols, float alpha, const float* a, size_t lda, const float* x, float beta,
                      float* y);
  // A vector of at least n ones (grown as needed, kept).
  const float* Ones(size_t n);

 private:
  cublasHandle_t handle_ = nullptr;
  carf::cuda::DeviceBuffer<float> ones_;
  size_t ones_size_ = 0;
};

}  // namespace carf::refer::cuda
