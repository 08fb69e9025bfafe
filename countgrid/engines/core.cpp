// The recurrent core of the population pass, compiled (see countgrid/engines/compiled.py for why and how).
//
// For each network p of a population it computes what countgrid.engines.backprop.torch_core computes:
//   D_t = b_h + constant W_c + varying_t W_v,
//   h_0 = f(D_0),  h_t = f(D_t + h_{t-1} R),  o_t = g(h_t W + b)   (g: sigmoid on the number words,
//   identity on the gestures)
// and, with backward, the SSE losses and the gradient of every parameter. Leaky-integrator units (tau > 1)
// keep the activations a_t = f(D_t + h_{t-1} R) apart and carry h_t = (1 - 1/tau) h_{t-1} + (1/tau) a_t,
// h_{-1} = 0 (see leak_forward); tau = 1 runs none of that code. A Jordan loop fed by the
// network's own (linear) gesture output is folded into the recurrence here, as backprop.fold_loop
// does in torch: R + W_g W_loop, with loop_start W_loop added to D_0 and b_g W_loop to every later D_t;
// its gradients are unfolded at the end. Its reductions run in a fixed order in scalar code, so the
// loop cells, like the others, train the same networks on any x86 CPU (in torch the fold's products
// take whichever kernel the CPU selects).
//
// The matrices are tiny (22 x 68 @ 68 x 68): in torch the time goes into call overhead and passes over
// temporaries, not arithmetic. Here each product is a register-blocked kernel whose epilogue applies the
// activation (forward) or its slope (backward) while the block is still in registers. A product's
// columns are computed in whole vectors; where it saves one, the outputs are packed right after the
// hidden units (68 hidden and 10 number units fill 5 vectors of 16, not 5 + 1), otherwise they start at
// a whole vector. The rows of R and W beyond H are zero, and a product writes only its own columns.
#include <cmath>
#include <cstdlib>
#include <cstring>
#if defined(__SSE__)
#include <xmmintrin.h>
#endif

namespace {

// The vector width and the register budget follow the machine -march=native describes: AVX-512 has 32
// registers of 16 floats, AVX2 16 of 8. The arithmetic of every element is the same either way (each sum
// runs over k in order; the one sum across lanes, the losses', runs in 8 lanes: add_by_eights), so both
// train the same networks to the same losses. -DCOUNTGRID_LANES=16 builds the AVX-512 layout on a CPU
// without it (each vector two 256-bit halves, slowly), so that a test checks its 16-lane packing and
// blocks on any x86 machine.
#if defined(__AVX512F__) || COUNTGRID_LANES == 16
constexpr int L = 16;      // floats per vector
constexpr int MAX_NV = 6;  // vectors per row of a register block: 4 rows x 6 = 24 accumulators
#else
constexpr int L = 8;
constexpr int MAX_NV = 2;  // 6 rows x 2 = 12 accumulators, 2 vectors of B and a broadcast: 15 of 16 registers
#endif
constexpr int MAX_OUTPUTS = 64;  // output columns the core handles (number units, one-hot 10 or phonetic, and 3 gesture components)
typedef float vf __attribute__((vector_size(4 * L)));
typedef int vi __attribute__((vector_size(4 * L)));
typedef unsigned int vu __attribute__((vector_size(4 * L)));

inline vi lanes() {
  vi v;
  for (int j = 0; j < L; ++j) v[j] = j;
  return v;
}

inline vf load(const float* p) { vf v; std::memcpy(&v, p, sizeof v); return v; }
inline void store(float* p, vf v) { std::memcpy(p, &v, sizeof v); }
// The first n lanes of v into p (all for n >= L), the rest of the vector at p left as it was.
inline void store_first(float* p, vf v, int n) { store(p, n >= L ? v : lanes() < n ? v : load(p)); }
inline vf splat(float x) { return x - vf{}; }  // x - 0 is x exactly (x + 0 is not, for -0), so it folds to a broadcast

// The losses' sums run in 8 lanes in either layout: lane m of 8 gathers the columns m, m + 8, ... of each
// row in turn, and the 8 lanes are added in order at the end. Summed in 16 lanes, columns m and m + 8
// would stay apart and the 10 number words' squared errors be added in another order: the same networks
// (no gradient depends on the sum), losses differing in their last bits from an AVX2 machine's.
static_assert(L % 8 == 0, "the losses' sums take a vector's lanes eight at a time");
typedef float v8 __attribute__((vector_size(32)));
inline void add_by_eights(v8& sum, vf v) {
  for (int h = 0; h < L / 8; ++h) {
    v8 part;
    std::memcpy(&part, reinterpret_cast<const float*>(&v) + 8 * h, sizeof part);
    sum += part;
  }
}

// exp with Cephes' expf polynomial (within 2 ulp); NaN stays NaN, so divergence shows as it does in torch.
inline vf vexp(vf x) {
  x = x > splat(88.0f) ? splat(88.0f) : x;
  x = x < splat(-87.0f) ? splat(-87.0f) : x;
  const vf magic = splat(12582912.0f);  // 1.5 * 2^23: adding and subtracting it rounds to an integer
  vf n = (x * 1.44269504088896341f + magic) - magic;
  vf r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  vf p = splat(1.9875691500e-4f);
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  vf y = p * (r * r) + r + 1.0f;
  vu bits = (vu)(__builtin_convertvector(n, vi) + 127) << 23;  // 2^n, n in [-126, 127]
  vf scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return y * scale;
}

inline vf vsigmoid(vf x) { return 1.0f / (1.0f + vexp(-x)); }

// tanh: 1 - 2 / (e^{2|x|} + 1) loses relative precision near 0, where the odd series to x^9 is exact
// to float precision (|x| < 0.3).
inline vf vtanh(vf x) {
  vf ax = x < 0.0f ? -x : x;
  vf big = 1.0f - 2.0f / (vexp(2.0f * ax) + 1.0f);
  big = x < 0.0f ? -big : big;
  vf x2 = x * x;
  vf small = x + x * x2 * (-1.0f / 3 + x2 * (2.0f / 15 + x2 * (-17.0f / 315 + x2 * (62.0f / 2835))));
  return ax < 0.3f ? small : big;
}

enum Epilogue { NONE = 0, SIGMOID = 1, TANH = 2, SLOPE_SIGMOID = 3, SLOPE_TANH = 4 };

inline vf finish(vf v, int epi, const float* h) {
  switch (epi) {
    case SIGMOID: return vsigmoid(v);
    case TANH: return vtanh(v);
    case SLOPE_SIGMOID: { vf s = load(h); return v * (s - s * s); }
    case SLOPE_TANH: { vf s = load(h); return v * (1.0f - s * s); }
    default: return v;
  }
}

// A product's accumulators can start from a pre-product over a few terms before the main one (the gesture
// input's part of the drive, added before the recurrence's as the drive is formed first): Pre describes
// it, over the first `cols` columns of the product.
struct Pre {
  int kd;
  const float* A;  // A(i, k) = A[i * ai + k]
  long ai;
  const float* B;  // row-major, stride ldb
  long ldb;
  int cols;
};

// C[MR x NV*L] = epi(from + pre + A @ B), A(i, k) = A[i*ai + k*ak], B row-major; `from` (rows of stride
// ldf; null: zero) may be C itself. The pre-product adds to the first pre->cols / L vectors of each row,
// the epilogue applies to the first epi_cols columns (h: the slope's source), the rest is stored as it
// is; only the first `cols` columns of each row are written (those after may belong to something else).
// PARTIAL: epi_cols or cols may end inside a vector (packed layouts); without, each is a whole number of
// vectors and the block is the same code as without the lane tests (its own instance: sharing one cost
// the other layouts 2 %).
template <int MR, int NV, bool PARTIAL>
void block(int kd, const float* A, long ai, long ak, const float* B, long ldb, float* C, long ldc, const float* from,
           long ldf, int epi, int epi_cols, const float* h, long ldh, const Pre* pre, int cols) {
  vf acc[MR][NV];
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < NV; ++j) acc[i][j] = from ? load(from + i * ldf + j * L) : vf{};
  if (pre) {
    const int pre_nv = pre->cols / L;
    for (int k = 0; k < pre->kd; ++k) {
      vf b[NV];
      for (int j = 0; j < NV; ++j) b[j] = j < pre_nv ? load(pre->B + k * pre->ldb + j * L) : vf{};
      for (int i = 0; i < MR; ++i) {
        vf a = splat(pre->A[i * pre->ai + k]);
        for (int j = 0; j < NV; ++j)
          if (j < pre_nv) acc[i][j] += a * b[j];
      }
    }
  }
  for (int k = 0; k < kd; ++k) {
    vf b[NV];
    for (int j = 0; j < NV; ++j) b[j] = load(B + k * ldb + j * L);
    for (int i = 0; i < MR; ++i) {
      vf a = splat(A[i * ai + k * ak]);
      for (int j = 0; j < NV; ++j) acc[i][j] += a * b[j];
    }
  }
  if constexpr (!PARTIAL) {
    for (int i = 0; i < MR; ++i)
      for (int j = 0; j < NV; ++j)
        store(C + i * ldc + j * L, j * L < epi_cols ? finish(acc[i][j], epi, h + i * ldh + j * L) : acc[i][j]);
    return;
  }
  const vi lane = lanes();
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < NV; ++j) {
      vf v = acc[i][j];
      if (const int e = epi_cols - j * L; e > 0) {
        vf f = finish(v, epi, h + i * ldh + j * L);
        v = e >= L ? f : lane < e ? f : v;
      }
      if (const int w = cols - j * L; w > 0) store_first(C + i * ldc + j * L, v, w);
    }
}

#define BLOCK_ARGS kd, A, ai, ak, B, ldb, C, ldc, from, ldf, epi, epi_cols, h, ldh, pre, cols

template <int MR, bool PARTIAL>
void row_block(int nv, int kd, const float* A, long ai, long ak, const float* B, long ldb, float* C, long ldc,
               const float* from, long ldf, int epi, int epi_cols, const float* h, long ldh, const Pre* pre,
               int cols) {
  switch (nv) {
    case 1: block<MR, 1, PARTIAL>(BLOCK_ARGS); break;
    case 2: block<MR, 2, PARTIAL>(BLOCK_ARGS); break;
    case 3: block<MR, 3, PARTIAL>(BLOCK_ARGS); break;
    case 4: block<MR, 4, PARTIAL>(BLOCK_ARGS); break;
    case 5: block<MR, 5, PARTIAL>(BLOCK_ARGS); break;
    default: block<MR, 6, PARTIAL>(BLOCK_ARGS); break;
  }
}

// Two multiply-adds a cycle of 4 cycles' latency need 8 independent accumulators; more hide the loads and the
// loop. On AVX2 (16 registers) 6 rows of 2 vectors trained condition 8 in 22 % less time than 4 rows.
inline int rows_per_block(int nv) { return nv == 1 ? 8 : nv == 2 ? 6 : 4; }

template <bool PARTIAL>
void row_panel(int mr, int nv, int kd, const float* A, long ai, long ak, const float* B, long ldb, float* C,
               long ldc, const float* from, long ldf, int epi, int epi_cols, const float* h, long ldh, const Pre* pre,
               int cols) {
  switch (mr) {
    case 1: row_block<1, PARTIAL>(nv, BLOCK_ARGS); break;
    case 2: row_block<2, PARTIAL>(nv, BLOCK_ARGS); break;
    case 3: row_block<3, PARTIAL>(nv, BLOCK_ARGS); break;
    case 4: row_block<4, PARTIAL>(nv, BLOCK_ARGS); break;
    case 5: row_block<5, PARTIAL>(nv, BLOCK_ARGS); break;
    case 6: row_block<6, PARTIAL>(nv, BLOCK_ARGS); break;
    case 7: row_block<7, PARTIAL>(nv, BLOCK_ARGS); break;
    default: row_block<8, PARTIAL>(nv, BLOCK_ARGS); break;
  }
}
#undef BLOCK_ARGS

// C[m x n] (n a multiple of L) = epi(from + pre + A @ B) in register blocks (from: rows of stride ldf, or
// null for zero; pass C itself to accumulate); the epilogue applies to the first epi_cols columns (all by
// default), the pre-product (if any) to its first pre->cols; only the first `cols` columns are written
// (all by default: the rest of the last vector is left as it was).
void gemm(int m, int n, int kd, const float* A, long ai, long ak, const float* B, long ldb, float* C, long ldc,
          const float* from, long ldf, int epi, const float* h = nullptr, long ldh = 0, int epi_cols = -1,
          const Pre* pre = nullptr, int cols = -1) {
  const int vectors = n / L, chunks = (vectors + MAX_NV - 1) / MAX_NV;
  epi_cols = epi == NONE ? 0 : epi_cols < 0 ? n : epi_cols;
  cols = cols < 0 ? n : cols;
  const auto panel = epi_cols % L || cols < n ? row_panel<true> : row_panel<false>;
  for (int c = 0, j0 = 0; c < chunks; ++c) {
    int nv = (vectors - j0 + (chunks - c) - 1) / (chunks - c);  // spread the vectors evenly over chunks
    // rows spread evenly over blocks: 22 rows in 6 + 6 + 5 + 5, not 6 + 6 + 6 + 4 (a short block has too
    // few accumulators to cover the multiply-adds' latency)
    const int step = rows_per_block(nv), blocks = (m + step - 1) / step;
    for (int b = 0, i = 0; b < blocks; ++b) {
      const int mr = (m - i + (blocks - b) - 1) / (blocks - b);
      Pre here;  // the pre-product's part in this block
      if (pre) here = {pre->kd, pre->A + i * pre->ai, pre->ai, pre->B + j0 * L, pre->ldb,
                       pre->cols - j0 * L < 0 ? 0 : pre->cols - j0 * L};
      panel(mr, nv, kd, A + i * ai, ai, ak, B + j0 * L, ldb, C + i * ldc + j0 * L, ldc,
            from ? from + i * ldf + j0 * L : nullptr, ldf, epi, epi_cols - j0 * L, h ? h + i * ldh + j0 * L : nullptr,
            ldh, pre ? &here : nullptr, cols - j0 * L);
      i += mr;
    }
    j0 += nv;
  }
}

inline int padded(int n) { return (n + L - 1) / L * L; }

// rows x cols (row stride src_ld) into rows x dst_ld, the padding columns zeroed
void copy_in(float* dst, long dst_ld, const float* src, long src_ld, int rows, int cols) {
  for (int r = 0; r < rows; ++r) {
    std::memcpy(dst + r * dst_ld, src + r * src_ld, cols * sizeof(float));
    std::memset(dst + r * dst_ld + cols, 0, (dst_ld - cols) * sizeof(float));
  }
}

struct Scratch {
  float* base;
  explicit Scratch(long floats) : base(static_cast<float*>(std::aligned_alloc(64, padded(floats) * 4))) {
    if (base) std::memset(base, 0, padded(floats) * 4);
  }
  ~Scratch() { std::free(base); }
};

// One network's matrix in the population: network p's copy starts at data + p * stride.
struct Matrix {
  float* data;
  long stride;
  float* of(int p) const { return data ? data + p * stride : nullptr; }
};

// The output-fed loop: h_t = f(D_t + h_{t-1} R + y_{t-1} W_loop) with y_{t-1} = h_{t-1} W_g + b_g is
// h_t = f(D_t + b_g W_loop + h_{t-1} (R + W_g W_loop)). M = R + W_g W_loop (the product first, as
// torch.baddbmm); every sum in order, every multiply-add an explicit std::fma: left as a * b + c,
// whether the compiler fuses it depends on the CPU it tunes for (-march=native: GCC 12 fused these
// differently with -mtune=znver2 than on an Intel CPU, and condition 4 trained other networks on an AMD
// machine), std::fma is one rounding everywhere, vectorised or not. So no CPU's vector width changes a
// bit, and the loops are ordered so that independent sums are innermost: a sum's chain of dependent
// multiply-adds then overlaps with the others' instead of stalling on each one's latency (written as
// chains, the fold and unfold took a fifth of condition 4's core).
void fold_loop(int H, int Kg, const float* R, const float* Wg, const float* Wl, float* M) {
  for (int i = 0; i < H; ++i) {
    float* m = M + long(i) * H;
    for (int j = 0; j < H; ++j) m[j] = 0;
    for (int k = 0; k < Kg; ++k) {
      const float w = Wg[i * Kg + k], *l = Wl + long(k) * H;
      for (int j = 0; j < H; ++j) m[j] = std::fma(w, l[j], m[j]);
    }
    for (int j = 0; j < H; ++j) m[j] = R[long(i) * H + j] + m[j];
  }
}

// sum[j] = sum_k x[k] Wl[k, j], in order of k
void loop_product(int H, int Kg, const float* x, const float* Wl, float* sum) {
  for (int j = 0; j < H; ++j) sum[j] = 0;
  for (int k = 0; k < Kg; ++k)
    for (int j = 0; j < H; ++j) sum[j] = std::fma(x[k], Wl[long(k) * H + j], sum[j]);
}

// The fold undone in the gradients, given dM = dL/dM (rows of stride ldm) and the sums of delta over
// t = 0 (first) and t >= 1 (later): dW_g += dM W_loop^T, db_g += W_loop later (both only `through` the loop), and
// dW_loop = W_g^T dM + b_g later^T + loop_start first^T (dR = dM is the caller's). Each of dW_g's sums
// runs over j in order; rows i are taken ROWS at a time so that their sums interleave.
void unfold_loop(int H, int Kg, const float* dM, long ldm, const float* first, const float* later,
                 const float* Wg, const float* bg, const float* Wl, const float* loop_start, float* dWg, float* dbg,
                 float* dWl, bool through) {
  constexpr int ROWS = 8;  // 8 sums in flight cover the latency of a multiply-add on two ports
  for (int k = 0; k < Kg; ++k) {
    const float* l = Wl + long(k) * H;
    for (int i0 = 0; through && i0 < H; i0 += ROWS) {
      const float* at[ROWS];  // a last block short of ROWS rows repeats its last row, its extra sums unused
      for (int i = 0; i < ROWS; ++i) at[i] = dM + (i0 + i < H ? i0 + i : H - 1) * ldm;
      float sum[ROWS] = {};
      for (int j = 0; j < H; ++j)
        for (int i = 0; i < ROWS; ++i) sum[i] = std::fma(at[i][j], l[j], sum[i]);
      for (int i = 0; i < ROWS && i0 + i < H; ++i) dWg[(i0 + i) * Kg + k] += sum[i];
    }
    float sum = 0;
    for (int j = 0; j < H; ++j) sum = std::fma(l[j], later[j], sum);
    if (through) dbg[k] += sum;
    float* row = dWl + long(k) * H;  // j innermost: each element's sum over i still runs in order
    for (int j = 0; j < H; ++j) row[j] = 0;
    for (int i = 0; i < H; ++i)
      for (int j = 0; j < H; ++j) row[j] = std::fma(Wg[i * Kg + k], dM[i * ldm + j], row[j]);
    for (int j = 0; j < H; ++j) row[j] = std::fma(loop_start[k], first[j], std::fma(bg[k], later[j], row[j]));
  }
}

// Leaky-integrator units, after a step's product has written a_t = f(z_t) into the hidden columns of its
// rows (S rows of h, stride ldh; prev: h_{t-1}'s rows, null at t = 0): a_t kept in act (stride lda) for the
// slopes, h = (1 - 1/tau) h_{t-1} + (1/tau) a_t in place of it, the first H columns only (packed, the
// outputs follow). Each element one explicit std::fma (keep * h_{t-1} rounded first), so that no CPU's
// tuning fuses it differently (see fold_loop).
void leak_forward(int S, int H, float keep, float take, const float* prev, float* h, long ldh, float* act, long lda) {
  for (int s = 0; s < S; ++s) {
    float *hs = h + s * ldh, *as = act + s * lda;
    const float* ps = prev ? prev + s * ldh : nullptr;
    for (int j = 0; j < H; ++j) {
      as[j] = hs[j];
      hs[j] = std::fma(take, as[j], ps ? keep * ps[j] : 0.0f);
    }
  }
}

// Back through a leaky step: C (S rows, stride ldc) holds the product's share of dL/dh_t (the outputs'
// and the recurrence's, dz_t W^T + delta_{t+1} R^T); dh (S rows, stride ldd) holds dL/dh_{t+1}
// (zero after the last step) and becomes dL/dh_t = C + (1 - 1/tau) dL/dh_{t+1}; C becomes
// delta_t = dL/dh_t f'(z_t) / tau, the slope from the activations a_t (act, stride lda). Explicit std::fma
// as in leak_forward; the slope is one rounding too.
void leak_backward(int S, int H, float keep, float take, bool sigmoid, float* C, long ldc, float* dh, long ldd,
                   const float* act, long lda) {
  for (int s = 0; s < S; ++s) {
    float *cs = C + s * ldc, *ds = dh + s * ldd;
    const float* as = act + s * lda;
    for (int j = 0; j < H; ++j) {
      const float d = std::fma(keep, ds[j], cs[j]), a = as[j];
      const float slope = sigmoid ? std::fma(-a, a, a) : std::fma(-a, a, 1.0f);
      ds[j] = d;
      cs[j] = d * slope * take;
    }
  }
}

// Denormal floats flushed to zero (FTZ) and read as zero (DAZ) for the length of a call, the caller's
// mode restored after. Late in training small gradients and Adam's second moments fall below FLT_MIN,
// and x86 arithmetic on denormals is many times slower (a run slowed about 6x in its last third).
// Set per call rather than per thread so the core's arithmetic never depends on what the calling
// thread set (torch.set_flush_denormal, another library); it costs two instructions a call.
// TensorFlow, the paper's framework, flushes denormals in its CPU threads too.
struct FlushDenormals {
#if defined(__SSE__)
  unsigned saved = _mm_getcsr();
  FlushDenormals() { _mm_setcsr(saved | 0x8040); }  // FTZ (bit 15) | DAZ (bit 6)
  ~FlushDenormals() { _mm_setcsr(saved); }
#endif
};

}  // namespace

extern "C" {

// Everything one call reads and writes; mirrored by countgrid.engines.compiled.Args. Each network's part of an
// input is contiguous (Matrix: network p at data + p * stride): constant [P,S,Ic] (trigger, visual: one
// value per sequence), varying [P,T,S,Iv] (gesture input, teacher-forced loop), number targets [T,S,Kn] (the same for every network), gesture targets
// [P,T,S,Kg]; with loop_row >= 0, loop_start [Kg] (the loop's input at t = 0, the same for every network).
// Parameters: input [Ic+Iv (+ the loop's Kg rows from loop_row), H], hidden_bias [H], recurrent [H,H],
// numbers [H,Kn] and gestures [H,Kg] with their biases. Without backward, outputs [P,T,S,Kn+Kg]; with, loss
// [P,2] (number, gesture SSE) and the gradient of every parameter (d_input's rows beyond those the core
// reads stay as the caller set them). tau: the hidden units' time constant (1: discrete time), one for the
// call: a population is repetitions of one cell, so its networks share it. Returns 0; 1 if memory ran out;
// 2 if the outputs exceed MAX_OUTPUTS columns; 3 if a folded loop has no gesture output.
struct Args {
  int P, T, S, H, Ic, Iv, Kn, Kg, activation, backward, loop_row;
  Matrix constant, varying;
  const float* number_targets;
  Matrix gesture_targets;
  const float* loop_start;
  Matrix input, hidden_bias, recurrent, numbers, numbers_bias, gestures, gestures_bias;
  float *outputs, *loss;
  Matrix d_input, d_hidden_bias, d_recurrent, d_numbers, d_numbers_bias, d_gestures,
      d_gestures_bias;  // the order of the parameters above
  double tau;
  // each block's factor on its squared errors in the loss trained on (train.loss: 1, or one over the block's
  // units x steps x sequences); the losses returned stay the sums of squared errors
  double scale_numbers, scale_gestures;
  // model.loop_gradient=stopped: the folded loop's output is an input to the next step, its gradient not
  // followed back (delta_t goes back through R, not M, and W_g and b_g get nothing by way of the loop)
  int loop_stopped;
};

int countgrid_core(const Args* a) {
  FlushDenormals flush;
  const int T = a->T, S = a->S, H = a->H, Ic = a->Ic, Iv = a->Iv, Kn = a->Kn, Kg = a->Kg, K = Kn + Kg;
  const int Hp = padded(H), Kp = padded(K);
  if (Kp > MAX_OUTPUTS) return 2;
  const bool fold = a->loop_row >= 0;
  if (fold && Kg == 0) return 3;
  // Leaky units: the two weights rounded from double once, as torch rounds the Python floats 1 - 1/tau
  // and 1/tau it multiplies a float32 tensor by.
  const bool leaky = a->tau != 1;
  const float keep = float(1 - 1 / a->tau), take = float(1 / a->tau);
  // Row layouts: forward F[t] = [h_t | y_{t-1}] (T+1 blocks of S rows), so that one product
  // h_t [R | W] gives the next pre-activation and this step's outputs; backward G[t] = [dz_t | delta_{t+1}],
  // so that one product G[t] [W^T ; R^T] gives delta_t, and one product h^T G all of dW and dR. Where
  // it saves a vector the parts are packed: y starts at column oc = H of F, delta at dc = K of G, and a
  // product writes only its own columns; otherwise each starts at a whole vector (oc = Hp, dc = Kp).
  const bool packed = padded(H + K) < Hp + Kp;
  const int oc = packed ? H : Hp, dc = packed ? K : Kp;
  const long ldF = padded(oc + K), ldG = padded(dc + H), rows = long(T) * S;
  const long wide = ldG > Ic && ldG > Iv ? ldG : Ic > Iv ? Ic : Iv;  // gcat holds [dW | dR], then dWv and dWc
  long sizes[] = {long(Hp) * ldF, long(ldG) * Hp, (rows + S) * ldF, rows * ldG, long(S) * Hp, long(Hp) * wide,
                  long(Ic) * Hp, long(Iv) * Hp, long(S) * Hp, long(Kp), 3L * Hp, rows * Kp, long(H) * H, 2L * Hp,
                  long(S) * ldF, fold ? long(S) * ldF : 0L, leaky ? rows * Hp : 0L, leaky ? long(S) * Hp : 0L};
  const int n_buffers = sizeof sizes / sizeof sizes[0];
  // A vector at a packed, unaligned column may read up to L - 1 floats past its row: each buffer has a
  // vector to spare after its last row.
  long total = 0;
  for (long n : sizes) total += padded(n) + L;
  Scratch scratch(total);
  if (!scratch.base) return 1;
  float* buffers[n_buffers];
  float* next = scratch.base;
  for (int i = 0; i < n_buffers; ++i) { buffers[i] = next; next += padded(sizes[i]) + L; }
  float *Bf = buffers[0], *Bb = buffers[1], *F = buffers[2], *G = buffers[3], *d0 = buffers[4], *gcat = buffers[5],
        *Wc = buffers[6], *Wv = buffers[7], *base = buffers[8], *row = buffers[9], *sums = buffers[10],
        *Y = buffers[11], *M = buffers[12], *loop_drive = buffers[13], *drive = buffers[14],
        *drive_first = buffers[15], *acts = buffers[16], *dh = buffers[17];
  const int fwd = a->activation == 0 ? SIGMOID : TANH, slope = a->activation == 0 ? SLOPE_SIGMOID : SLOPE_TANH;
  const vi column = lanes();  // column indices of an output vector, to pick the number and gesture columns
  // Targets padded to whole vectors, written before they are read as vectors (the number words once:
  // they are the same for every network).
  if (a->backward)
    for (long r = 0; r < rows; ++r)
      for (int j = 0; j < Kn; ++j) Y[r * Kp + j] = a->number_targets[r * Kn + j];
  auto Ft = [&](int t) { return F + t * S * ldF; };
  auto Gt = [&](int t) { return G + t * S * ldG; };

  for (int p = 0; p < a->P; ++p) {
    const float* Win = a->input.of(p);
    const float *R = a->recurrent.of(p), *Wn = a->numbers.of(p), *Wg = a->gestures.of(p);
    const float* back = fold && a->loop_stopped ? R : nullptr;  // R^T for the backward product, not M^T
    const float* Wl = fold ? Win + long(a->loop_row) * H : nullptr;
    if (fold) {  // R + W_g W_loop; loop_start W_loop (t = 0) and b_g W_loop (t >= 1) into loop_drive
      fold_loop(H, Kg, R, Wg, Wl, M);
      loop_product(H, Kg, a->loop_start, Wl, loop_drive);
      loop_product(H, Kg, a->gestures_bias.of(p), Wl, loop_drive + Hp);
      R = M;
    }
    copy_in(Wc, Hp, Win, H, Ic, H);
    copy_in(Wv, Hp, Win + long(Ic) * H, H, Iv, H);
    for (int i = 0; i < H; ++i) {  // Bf = [R | W] and Bb = [W^T ; R^T] (from row dc), padding zero (set once)
      std::memcpy(Bf + i * ldF, R + i * H, H * sizeof(float));
      for (int j = 0; j < Kn; ++j) Bf[i * ldF + oc + j] = Wn[i * Kn + j];
      for (int j = 0; j < Kg; ++j) Bf[i * ldF + oc + Kn + j] = Wg[i * Kg + j];
      for (int j = 0; j < H; ++j) Bb[(dc + j) * Hp + i] = (back ? back : R)[i * H + j];
      for (int j = 0; j < K; ++j) Bb[j * Hp + i] = Bf[i * ldF + oc + j];
    }

    // Drive: base_s = b_h + constant_s Wc once per sequence; D_t = base + first|later + varying_t Wv. The
    // rows [base (+ the loop's first or later) | output biases] are laid out once (D0 for t = 0, D1 after);
    // each step's product starts from them and adds the gesture input first (Pre), as if D_t had been
    // written out, without a pass over F for it.
    const float* bias = a->hidden_bias.of(p);
    for (int s = 0; s < S; ++s) copy_in(base + s * Hp, Hp, bias, H, 1, H);
    if (Ic) gemm(S, Hp, Ic, a->constant.of(p), Ic, 1, Wc, Hp, base, Hp, base, Hp, NONE);
    std::memset(row, 0, Kp * sizeof(float));
    if (Kn) std::memcpy(row, a->numbers_bias.of(p), Kn * sizeof(float));
    if (Kg) std::memcpy(row + Kn, a->gestures_bias.of(p), Kg * sizeof(float));
    float* const D0 = fold ? drive_first : drive;
    for (int s = 0; s < S; ++s) {
      for (int j = 0; j < Hp; j += L) {
        vf b = load(base + s * Hp + j);
        store(drive + s * ldF + j, fold ? b + load(loop_drive + Hp + j) : b);
        if (fold) store(D0 + s * ldF + j, b + load(loop_drive + j));
      }
      for (int j = 0; j < K; ++j) {  // the output biases (packed: over base's padding)
        drive[s * ldF + oc + j] = row[j];
        if (fold) D0[s * ldF + oc + j] = row[j];
      }
    }
    auto gesture_input = [&](int t) { return Pre{Iv, a->varying.of(p) + long(t) * S * Iv, Iv, Wv, Hp, Hp}; };
    // Forward: h_t = f(D_t + h_{t-1} R) and y_{t-1} = h_{t-1} W + b in one product, the activation on the
    // first oc columns (unpacked, padded hidden units are f(0), multiplied by the zero rows of R and W).
    // The products read h_{t-1} over its H columns alone (F_0's output columns hold the biases, unused:
    // there is no y_{-1}); packed, the gesture input's part adds a * 0 (Wv's padding) to the output
    // columns in the vector they share with the hidden units.
    // Leaky units: after each step's product, its activations into acts[t] and the leaky state in their place.
    auto acts_t = [&](int t) { return acts + long(t) * S * Hp; };
    Pre pre = gesture_input(0);
    gemm(S, Hp, 0, nullptr, 0, 0, nullptr, 0, F, ldF, D0, ldF, fwd, nullptr, 0, oc, Iv ? &pre : nullptr);
    if (leaky) leak_forward(S, H, keep, take, nullptr, F, ldF, acts_t(0), Hp);
    for (int t = 1; t < T; ++t) {
      pre = gesture_input(t);
      gemm(S, int(ldF), H, Ft(t - 1), ldF, 1, Bf, ldF, Ft(t), ldF, drive, ldF, fwd, nullptr, 0, oc,
           Iv ? &pre : nullptr);
      if (leaky) leak_forward(S, H, keep, take, Ft(t - 1), Ft(t), ldF, acts_t(t), Hp);
    }
    gemm(S, Kp, H, Ft(T - 1), ldF, 1, Bf + oc, ldF, Ft(T) + oc, ldF, drive + oc, ldF, NONE, nullptr, 0, -1, nullptr, K);
    for (long r = 0; r < rows; ++r) {  // the number units' sigmoid
      float* y = F + (r + S) * ldF + oc;
      for (int j = 0; j < Kn; j += L) store_first(y + j, vsigmoid(load(y + j)), Kn - j);
    }
    if (!a->backward) {  // the outputs are what a forward call is for (training needs only the losses)
      float* op = a->outputs + p * rows * K;
      for (long r = 0; r < rows; ++r) std::memcpy(op + r * K, F + (r + S) * ldF + oc, K * sizeof(float));
      continue;
    }

    // Losses and dz = dL/d(output pre-activation) into the dz columns of G, zero after them (G[T-1]'s
    // delta columns stay zero: there is no delta_T; the others are written by the backward products).
    // 2 x a factor of 1 is 2 exactly: the sum's gradients are computed as they were before the factors
    const vf twice_n = splat(float(2 * a->scale_numbers)), twice_g = splat(float(2 * a->scale_gestures));
    v8 sse_n = {}, sse_g = {};
    const float* yg = a->gesture_targets.of(p);
    for (long r = 0; r < rows; ++r)
      for (int j = 0; j < Kg; ++j) Y[r * Kp + Kn + j] = yg[r * Kg + j];
    for (long r = 0; r < rows; ++r) {
      const float* y = F + (r + S) * ldF + oc;
      for (int j = 0; j < Kp; j += L) {
        vf o = load(y + j), err = o - load(Y + r * Kp + j);
        auto is_number = column + j < Kn, is_gesture = (column + j >= Kn) & (column + j < K);
        vf sq = err * err;
        add_by_eights(sse_n, is_number ? sq : vf{});
        add_by_eights(sse_g, is_gesture ? sq : vf{});
        store(G + r * ldG + j, is_number ? twice_n * err * o * (1.0f - o) : is_gesture ? twice_g * err : vf{});
      }
    }
    float ln = 0, lg = 0;
    for (int j = 0; j < 8; ++j) { ln += sse_n[j]; lg += sse_g[j]; }
    a->loss[2 * p] = ln;
    a->loss[2 * p + 1] = lg;

    // Backward: delta_t = [dz_t | delta_{t+1}] [W^T ; R^T] * f'(h_t), into G[t-1] (delta_0 into d0), its
    // first oc columns (packed, the next row's dz follows the H deltas).
    // Leaky units: the product without the slope, then leak_backward (dh: dL/dh_{t+1}, zero after the last step).
    if (leaky) std::memset(dh, 0, S * Hp * sizeof(float));
    for (int t = T - 1; t >= 0; --t) {
      float* C = t > 0 ? Gt(t - 1) + dc : d0;
      if (!leaky) {
        gemm(S, Hp, t == T - 1 ? dc : dc + H, Gt(t), ldG, 1, Bb, Hp, C, t > 0 ? ldG : Hp, nullptr, 0, slope, Ft(t),
             ldF, -1, nullptr, oc);
        continue;
      }
      const long ldc = t > 0 ? ldG : Hp;
      gemm(S, Hp, t == T - 1 ? dc : dc + H, Gt(t), ldG, 1, Bb, Hp, C, ldc, nullptr, 0, NONE, nullptr, 0, -1, nullptr,
           oc);
      leak_backward(S, H, keep, take, slope == SLOPE_SIGMOID, C, ldc, dh, Hp, acts_t(t), Hp);
    }
    // [dW | dR] = sum_t h_t^T [dz_t | delta_{t+1}]: one product over all steps.
    gemm(H, int(ldG), int(rows), F, 1, ldF, G, ldG, gcat, ldG, nullptr, 0, NONE);
    if (Kn) copy_in(a->d_numbers.of(p), Kn, gcat, ldG, H, Kn);
    if (Kg) copy_in(a->d_gestures.of(p), Kg, gcat + Kn, ldG, H, Kg);
    copy_in(a->d_recurrent.of(p), H, gcat + dc, ldG, H, H);
    vf zsum[MAX_OUTPUTS / L] = {};  // packed, the lanes after the K outputs sum deltas, unused
    for (long r = 0; r < rows; ++r)
      for (int j = 0; j < Kp; j += L) zsum[j / L] += load(G + r * ldG + j);
    for (int j = 0; j < Kn; ++j) a->d_numbers_bias.of(p)[j] = zsum[j / L][j % L];
    for (int j = 0; j < Kg; ++j) a->d_gestures_bias.of(p)[j] = zsum[(Kn + j) / L][(Kn + j) % L];
    // dWv = sum_t varying_t^T delta_t (delta_0 in d0, delta_t in G[t-1]); packed, the next row's dz after
    // a delta's H columns makes columns of gcat, base and sums beyond H that nothing reads.
    float* d_input = a->d_input.of(p);
    if (Iv) {
      gemm(Iv, Hp, S, a->varying.of(p), 1, Iv, d0, Hp, gcat, Hp, nullptr, 0, NONE);
      gemm(Iv, Hp, int((T - 1) * S), a->varying.of(p) + long(S) * Iv, 1, Iv, G + dc, ldG, gcat, Hp, gcat, Hp, NONE);
      copy_in(d_input + long(Ic) * H, H, gcat, Hp, Iv, H);
    }
    // base: per sequence, delta summed over steps t >= 1 (what the folded loop's later-steps term needs),
    // then with delta_0 added: what the constant inputs and the hidden bias see.
    std::memset(base, 0, S * Hp * sizeof(float));
    for (int t = 0; t < T - 1; ++t)
      for (int s = 0; s < S; ++s)
        for (int j = 0; j < Hp; j += L) store(base + s * Hp + j, load(base + s * Hp + j) + load(Gt(t) + s * ldG + dc + j));
    for (int j = 0; j < Hp; j += L) {
      vf later = {}, first = {};
      for (int s = 0; s < S; ++s) { later += load(base + s * Hp + j); first += load(d0 + s * Hp + j); }
      store(sums + j, later + first);
      store(sums + Hp + j, first);
      store(sums + 2 * Hp + j, later);
    }
    std::memcpy(a->d_hidden_bias.of(p), sums, H * sizeof(float));
    if (fold)
      unfold_loop(H, Kg, gcat + dc, ldG, sums + Hp, sums + 2 * Hp, Wg, a->gestures_bias.of(p), Wl, a->loop_start,
                  a->d_gestures.of(p), a->d_gestures_bias.of(p), d_input + long(a->loop_row) * H, !a->loop_stopped);
    for (long i = 0; i < S * Hp; i += L) store(base + i, load(base + i) + load(d0 + i));
    if (Ic) {
      gemm(Ic, Hp, S, a->constant.of(p), 1, Ic, base, Hp, gcat, Hp, nullptr, 0, NONE);
      copy_in(d_input, H, gcat, Hp, Ic, H);
    }
  }
  return 0;
}

}  // extern "C"

extern "C" {

// One Adam step over `count` tensors, in the order of operations of torch.optim.Adam:
// m <- m + (1 - beta1) (g - m), v <- beta2 v + (1 - beta2) g g, p <- p - step_size (m / (sqrt(v) / bc2_sqrt + eps)),
// where step_size = lr / (1 - beta1^step), bc2_sqrt = sqrt(1 - beta2^step); 1 - beta comes in from the caller,
// who computes it in double as torch does (1.0f - 0.999f is not 0.001f).
void countgrid_adam(int count, float* const* params, const float* const* grads, float* const* m, float* const* v,
                    const long* sizes, float step_size, float bc2_sqrt, float beta2, float one_minus_beta1,
                    float one_minus_beta2, float eps) {
  FlushDenormals flush;
  for (int c = 0; c < count; ++c) {
    float *p = params[c], *mc = m[c], *vc = v[c];
    const float* g = grads[c];
    for (long i = 0; i < sizes[c]; ++i) {
      float gi = g[i];
      float mi = mc[i] + one_minus_beta1 * (gi - mc[i]);
      float vi = vc[i] * beta2 + one_minus_beta2 * gi * gi;
      mc[i] = mi;
      vc[i] = vi;
      p[i] -= step_size * (mi / (__builtin_sqrtf(vi) / bc2_sqrt + eps));
    }
  }
}

// Adam's step number `step` (from 1) with its hyperparameters as the optimiser holds them, in double: the step
// size and bias correction computed in double with pow, as torch.optim.Adam computes them in Python (whose **
// calls pow), each rounded to float once for the update. The one place both the chunk loop and
// compiled.Adam take a step from. eps_hat (train.adam_eps_form=epsilon_hat): eps is TensorFlow's "epsilon hat",
// added to sqrt(v) itself, which is the update above with eps / bc2_sqrt (engines.adam_eps).
void countgrid_adam_step(int count, float* const* params, const float* const* grads, float* const* m, float* const* v,
                         const long* sizes, double lr, double beta1, double beta2, double eps, long step, int eps_hat) {
  const double step_size = lr / (1 - std::pow(beta1, double(step)));
  const double bc2_sqrt = std::pow(1 - std::pow(beta2, double(step)), 0.5);
  countgrid_adam(count, params, grads, m, v, sizes, float(step_size), float(bc2_sqrt), float(beta2), float(1 - beta1),
                 float(1 - beta2), float(eps_hat ? eps / bc2_sqrt : eps));
}

// A chunk of training in one call (CompiledEngine.train_chunk): per sub-epoch c, the core on that sub-epoch's
// inputs (each input's sub-epoch c at its sub-epoch 0 + c * its step, in floats), the losses into
// losses[c] ([count, P, 2]) and Adam's step (countgrid_adam_step, as compiled.Adam.step takes it, so a chunk
// trains the same networks either way). Sub-epoch 0's core call is the caller's (its checked path). In Python this loop cost 27-63 us a sub-epoch, whatever the
// population's size (docs/speed.md).
struct Training {
  int count;
  Matrix constant, varying, gesture_targets;  // sub-epoch 0 of each input
  long constant_step, varying_step, gesture_targets_step;
  float* losses;
  int tensors;  // Adam's: as countgrid_adam_step's arguments
  float* const* params;
  const float* const* grads;
  float *const *m, *const *v;
  const long* sizes;
  double lr, beta1, beta2, eps;
  long steps_before;  // Adam steps taken before the chunk
  int eps_hat;        // Adam's eps as TensorFlow adds it (countgrid_adam_step)
};

int countgrid_train(const Args* a, const Training* t) {
  Args at = *a;  // the caller's Args keep sub-epoch 0's addresses
  const long loss_floats = 2L * a->P;
  for (int c = 0; c < t->count; ++c) {
    if (c > 0) {
      auto move = [c](Matrix m, long step) { return Matrix{m.data ? m.data + c * step : nullptr, m.stride}; };
      at.constant = move(t->constant, t->constant_step);
      at.varying = move(t->varying, t->varying_step);
      at.gesture_targets = move(t->gesture_targets, t->gesture_targets_step);
      if (const int status = countgrid_core(&at)) return status;
    }
    std::memcpy(t->losses + c * loss_floats, a->loss, loss_floats * sizeof(float));
    countgrid_adam_step(t->tensors, t->params, t->grads, t->m, t->v, t->sizes, t->lr, t->beta1, t->beta2, t->eps,
                        t->steps_before + c + 1, t->eps_hat);
  }
  return 0;
}

}  // extern "C"

extern "C" {

// How this build vectorises, for a run's record (countgrid.provenance): floats per vector, and the
// instruction sets -march=native enabled that the compiler used for them.
int countgrid_lanes() { return L; }

const char* countgrid_isa() {
  return ""
#ifdef __SSE4_2__
         " SSE4.2"
#endif
#ifdef __AVX__
         " AVX"
#endif
#ifdef __AVX2__
         " AVX2"
#endif
#ifdef __FMA__
         " FMA"
#endif
#ifdef __AVX512F__
         " AVX-512F"
#endif
#ifdef __AVX512BW__
         " AVX-512BW"
#endif
#ifdef __AVX512VL__
         " AVX-512VL"
#endif
#ifdef __ARM_NEON
         " NEON"
#endif
      ;
}

const char* countgrid_compiler() { return __VERSION__; }

}  // extern "C"
