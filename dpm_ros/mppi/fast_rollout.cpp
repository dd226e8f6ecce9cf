// Blocked CPU rollout of the shipped models (FF-NN, DPM) for SMPPI: dpm_ros/mppi/fast_rollout.py.
//
// Why: the torch path runs each of the T steps over all K samples, kernel after kernel, so every
// activation and every physics temporary goes through memory between kernels and each step pays
// op dispatch.  Here a block of B samples (B a multiple of the SIMD width) goes through the whole
// MLP and every physics sub-step of a step, for all T steps, before the next block starts: its
// activations stay in L1/L2, the physics runs in registers, and the threads split the blocks.
//
// The equations are the torch model's (dpm_ros/models/dpm.py, physics.py, trunk.py), term by
// term in the same order; test/test_fast_rollout.py pins both paths together.  No -ffast-math:
// IEEE semantics (NaN propagation of clamp, the same rounding of each operation).
// Transcendentals: SLEEF's 1-ulp AVX2 functions exported by libtorch_cpu (what torch's own CPU
// kernels call) when present, else the C library per lane.
#include <cmath>
#include <cstring>
#include <cstdint>
#include <thread>
#include <vector>
#include <algorithm>
#if defined(__AVX2__)
#include <immintrin.h>
#endif

typedef float v8f __attribute__((vector_size(32)));
typedef double v4d __attribute__((vector_size(32)));

#if defined(__AVX2__)
extern "C" {
__m256 Sleef_atanf8_u10avx2(__m256) __attribute__((weak));
__m256 Sleef_sinf8_u10avx2(__m256) __attribute__((weak));
__m256 Sleef_cosf8_u10avx2(__m256) __attribute__((weak));
__m256 Sleef_expf8_u10avx2(__m256) __attribute__((weak));
__m256d Sleef_atand4_u10avx2(__m256d) __attribute__((weak));
__m256d Sleef_sind4_u10avx2(__m256d) __attribute__((weak));
__m256d Sleef_cosd4_u10avx2(__m256d) __attribute__((weak));
__m256d Sleef_expd4_u10avx2(__m256d) __attribute__((weak));
}
#define SLEEF_OR_LANES(V, W, name, sleef, libm)                     \
  static inline V name(V x) {                                        \
    if (sleef) { V r; auto y = sleef((decltype(sleef(x)))x); std::memcpy(&r, &y, sizeof r); return r; } \
    V r; for (int i = 0; i < W; ++i) r[i] = libm(x[i]); return r;    \
  }
#else
#define SLEEF_OR_LANES(V, W, name, sleef, libm)                     \
  static inline V name(V x) { V r; for (int i = 0; i < W; ++i) r[i] = libm(x[i]); return r; }
#endif

SLEEF_OR_LANES(v8f, 8, vatan, Sleef_atanf8_u10avx2, std::atan)
SLEEF_OR_LANES(v8f, 8, vsin, Sleef_sinf8_u10avx2, std::sin)
SLEEF_OR_LANES(v8f, 8, vcos, Sleef_cosf8_u10avx2, std::cos)
SLEEF_OR_LANES(v8f, 8, vexp, Sleef_expf8_u10avx2, std::exp)
SLEEF_OR_LANES(v4d, 4, vatan, Sleef_atand4_u10avx2, std::atan)
SLEEF_OR_LANES(v4d, 4, vsin, Sleef_sind4_u10avx2, std::sin)
SLEEF_OR_LANES(v4d, 4, vcos, Sleef_cosd4_u10avx2, std::cos)
SLEEF_OR_LANES(v4d, 4, vexp, Sleef_expd4_u10avx2, std::exp)

template <class T> struct VT;
template <> struct VT<float> { typedef v8f V; enum { W = 8 }; };
template <> struct VT<double> { typedef v4d V; enum { W = 4 }; };

template <class V, class T> static inline V splat(T s) { return V{} + s; }   // a broadcast (GCC vector extension)
template <class V, class T> static inline V load(const T* p) { V v; std::memcpy(&v, p, sizeof v); return v; }
template <class V, class T> static inline void store(T* p, V v) { std::memcpy(p, &v, sizeof v); }
// a·b + c in one rounding where the CPU has FMA (the GEMM's inner product, as MKL's)
#if defined(__FMA__)
static inline v8f fmadd(v8f a, v8f b, v8f c) { return (v8f)_mm256_fmadd_ps((__m256)a, (__m256)b, (__m256)c); }
static inline v4d fmadd(v4d a, v4d b, v4d c) { return (v4d)_mm256_fmadd_pd((__m256d)a, (__m256d)b, (__m256d)c); }
#else
template <class V> static inline V fmadd(V a, V b, V c) { return a * b + c; }
#endif
// torch.clamp: max then min, NaN propagates (a comparison with NaN is false: the value is kept)
template <class V> static inline V vmaxv(V x, V lo) { return x < lo ? lo : x; }
template <class V> static inline V vminv(V x, V hi) { return x > hi ? hi : x; }

// Layout of the float parameter block P (doubles, cast to T); mirrored in fast_rollout.py.
enum {
  P_DT, P_H, P_LOW, P_LF, P_LR, P_MASS, P_IZ, P_FZF, P_FZR, P_GAIN, P_LIM, P_SIGF, P_SIGR,
  P_CARRY_AF, P_CARRY_AR, P_CARRY_D, P_TSTD0, P_TSTD1, P_TSTD2,
  P_KEEP0,                      // learned_lag: keep factor of sub-step i at P_KEEP0 + i (up to 64)
  P_COEF = P_KEEP0 + 64,        // 4 × 9: base, span, scale, offset
  P_SIZE = P_COEF + 36
};
// Integer options I
enum { I_KIND, I_H, I_NLAYERS, I_SUBSTEPS, I_STEERING, I_RELAX, I_GUARD, I_BLOCK, I_THREADS, I_SIZE };

template <class T>
struct Net {
  int nl;                       // layers (hidden + out)
  const int* width;             // nl + 1 widths: inputs, hidden..., outputs
  const T* const* w;            // per layer (J × I) row-major
  const T* const* b;            // per layer (J)
  const T* mean; const T* std;  // input normalization (inputs)
};

// out (J, B) = act(W (J × I) · in (I, B) + b), batch innermost.  Register tile: R rows × NV vectors
// (R·NV accumulators + NV inputs + 1 broadcast weight within AVX2's 16 registers).
template <class T, int NV, int R>
static void layer(const T* W, const T* bias, const T* in, T* out, int I, int J, int B, bool relu) {
  typedef typename VT<T>::V V;
  const int w = VT<T>::W;
  for (int j0 = 0; j0 < J; j0 += R) {
    const T* wr[R];
    for (int jj = 0; jj < R; ++jj) wr[jj] = W + (size_t)std::min(j0 + jj, J - 1) * I;
    for (int b0 = 0; b0 < B; b0 += w * NV) {
      V acc[R][NV];
#pragma GCC unroll 8
      for (int jj = 0; jj < R; ++jj)
#pragma GCC unroll 8
        for (int v = 0; v < NV; ++v) acc[jj][v] = splat<V>(T(0));
      const T* ip = in + b0;
      for (int i = 0; i < I; ++i, ip += B) {
        V x[NV];
#pragma GCC unroll 8
        for (int v = 0; v < NV; ++v) x[v] = load<V>(ip + v * w);
#pragma GCC unroll 8
        for (int jj = 0; jj < R; ++jj) {
          V wv = splat<V>(wr[jj][i]);
#pragma GCC unroll 8
          for (int v = 0; v < NV; ++v) acc[jj][v] = fmadd(wv, x[v], acc[jj][v]);
        }
      }
      for (int jj = 0; jj < R && j0 + jj < J; ++jj) {
        V bv = splat<V>(bias[j0 + jj]);
        for (int v = 0; v < NV; ++v) {
          V y = acc[jj][v] + bv;
          if (relu) y = y < splat<V>(T(0)) ? splat<V>(T(0)) : y;   // torch.relu(NaN) = NaN
          store(out + (size_t)(j0 + jj) * B + b0 + v * w, y);
        }
      }
    }
  }
}

template <class T>
static void mlp(const Net<T>& net, const T* x, T* xn, T* buf0, T* buf1, T* z, int B) {
  const int nin = net.width[0];
  for (int f = 0; f < nin; ++f)
    for (int b = 0; b < B; ++b) xn[f * B + b] = (x[f * B + b] - net.mean[f]) / net.std[f];
  const T* in = xn;
  T* bufs[2] = {buf0, buf1};
  for (int l = 0; l < net.nl; ++l) {
    bool last = l == net.nl - 1;
    T* out = last ? z : bufs[l & 1];
    int I = net.width[l], J = net.width[l + 1];
    const bool two = B % (VT<T>::W * 2) == 0;
    if (J % 4 != 0 && J % 3 == 0)      // the DPM's 9 coefficients: 3 tiles of 3 rows, none wasted
      two ? layer<T, 2, 3>(net.w[l], net.b[l], in, out, I, J, B, !last) : layer<T, 1, 3>(net.w[l], net.b[l], in, out, I, J, B, !last);
    else
      two ? layer<T, 2, 4>(net.w[l], net.b[l], in, out, I, J, B, !last) : layer<T, 1, 4>(net.w[l], net.b[l], in, out, I, J, B, !last);
    in = out;
  }
}

template <class V, class T>
struct Slip { V f, r; };

// physics.slip_angles: (δ − atan((vy + lf·r)/vx_safe), −atan((vy − lr·r)/vx_safe))
template <class V, class T>
static inline Slip<V, T> slip(V vx, V vy, V r, V delta, T lf, T lr, T low) {
  V vxs = vmaxv(vx, splat<V>(low));
  Slip<V, T> s;
  s.f = delta - vatan((vy + splat<V>(lf) * r) / vxs);
  s.r = -vatan((vy - splat<V>(lr) * r) / vxs);
  return s;
}

// DeepPacejkaModel._relax: a = exp(−clamp(vx, low)·h / σ); a·α + (1 − a)·α_kin
template <class V, class T>
static inline V relax(V alpha, V kin, V vx, T sigma, T h, T low) {
  V travel = -vmaxv(vx, splat<V>(low)) * splat<V>(h);
  V a = vexp(travel / splat<V>(sigma));
  return a * alpha + (splat<V>(T(1)) - a) * kin;
}

// physics.pacejka: fz·D·sin(C·atan(B·α − E·(B·α − atan(B·α))))
template <class V, class T>
static inline V pacejka(V alpha, V b, V c, V d, V e, T fz) {
  V ba = b * alpha;
  return splat<V>(fz) * d * vsin(c * vatan(ba - e * (ba - vatan(ba))));
}

template <class T>
struct Model {
  const int* I;
  T P[P_SIZE];
};

// One prediction step of a block: x (inputs, B) the raw history window (row j·5 + f), z (outputs, B)
// the last layer; writes the next state into nx (3, B) and updates the carry (a_f, a_r, d_act).
template <class T>
static void physics(const Model<T>& m, const T* x, const T* z, T* nx, T* caf, T* car, T* cd, int B) {
  typedef typename VT<T>::V V;
  const int w = VT<T>::W;
  const T* P = m.P;
  const int kind = m.I[I_KIND];
  if (kind == 0) {   // FF-NN: residual z·target_std
    for (int c = 0; c < 3; ++c)
      for (int b0 = 0; b0 < B; b0 += w) {
        V x0 = load<V>(x + c * B + b0);
        store(nx + c * B + b0, x0 + load<V>(z + c * B + b0) * splat<V>(P[P_TSTD0 + c]));
      }
    return;
  }
  const int n = m.I[I_SUBSTEPS], steering = m.I[I_STEERING];
  const bool relaxation = m.I[I_RELAX] != 0, guard = m.I[I_GUARD] != 0, actuated = steering == 2;
  const T h = P[P_H], low = P[P_LOW], lf = P[P_LF], lr = P[P_LR], mass = P[P_MASS], iz = P[P_IZ];
  const T fzf = P[P_FZF], fzr = P[P_FZR], sigf = P[P_SIGF], sigr = P[P_SIGR];
  const V gain = splat<V>(P[P_GAIN]), lim = splat<V>(P[P_LIM]);
  for (int b0 = 0; b0 < B; b0 += w) {
    V co[9];
    for (int c = 0; c < 9; ++c) {
      V zc = load<V>(z + c * B + b0);
      V base = splat<V>(P[P_COEF + c]), span = splat<V>(P[P_COEF + 9 + c]);
      V s;
      if (guard) {
        V u = zc + splat<V>(P[P_COEF + 27 + c]);
        s = base + span * (splat<V>(T(1)) / (splat<V>(T(1)) + vexp(-u)));   // torch.sigmoid
      } else {
        s = base + span * zc;
      }
      co[c] = s * splat<V>(P[P_COEF + 18 + c]);
    }
    const V fx = co[0], bf = co[1], cf = co[2], df = co[3], ef = co[4], br = co[5], cr = co[6], dr = co[7], er = co[8];
    const V vx0 = load<V>(x + 0 * B + b0), vy0 = load<V>(x + 1 * B + b0), r0 = load<V>(x + 2 * B + b0);
    const V cmd = load<V>(x + 3 * B + b0);
    V vx = vx0, vy = vy0, r = r0;
    V a_f = load<V>(caf + b0), a_r = load<V>(car + b0), d_act = load<V>(cd + b0);
    V delta = cmd;
    for (int i = 0; i < n; ++i) {
      if (actuated) {
        V d_next = d_act + vminv(vmaxv((cmd - d_act) * gain, -lim), lim);
        delta = splat<V>(T(0.5)) * (d_act + d_next);
        d_act = d_next;
      } else if (steering == 1) {
        V prev = load<V>(x + 8 * B + b0);        // history step 1's δ
        delta = cmd + splat<V>(P[P_KEEP0 + i]) * (prev - cmd);
      } else {
        delta = cmd;
      }
      if (!relaxation) {
        Slip<V, T> s = slip<V, T>(vx, vy, r, delta, lf, lr, low);
        a_f = s.f; a_r = s.r;
      } else if (i > 0) {
        Slip<V, T> s = slip<V, T>(vx, vy, r, delta, lf, lr, low);
        a_f = relax<V, T>(a_f, s.f, vx, sigf, h, low);
        a_r = relax<V, T>(a_r, s.r, vx, sigr, h, low);
      }
      V fy_f = pacejka<V, T>(a_f, bf, cf, df, ef, fzf);
      V fy_r = pacejka<V, T>(a_r, br, cr, dr, er, fzr);
      // physics.bicycle_terms
      V cos_d = vcos(delta), sin_d = vsin(delta);
      V M = splat<V>(mass);
      V dvx = (fx - fy_f * sin_d + M * vy * r) / M;
      V dvy = (fy_r + fy_f * cos_d - M * vx * r) / M;
      V dyaw = (fy_f * cos_d * splat<V>(lf) - fy_r * splat<V>(lr)) / splat<V>(iz);
      V H = splat<V>(h);
      vx = vx + H * dvx; vy = vy + H * dvy; r = r + H * dyaw;
    }
    if (relaxation) {
      Slip<V, T> s = slip<V, T>(vx, vy, r, delta, lf, lr, low);
      a_f = relax<V, T>(a_f, s.f, vx, sigf, h, low);
      a_r = relax<V, T>(a_r, s.r, vx, sigr, h, low);
    }
    store(caf + b0, a_f); store(car + b0, a_r); store(cd + b0, d_act);
    // the residual, then added to the state (rollout: buf[now-1] = buf[now] + (x' − x))
    store(nx + 0 * B + b0, vx0 + (vx - vx0));
    store(nx + 1 * B + b0, vy0 + (vy - vy0));
    store(nx + 2 * B + b0, r0 + (r - r0));
  }
}

// Blocks [blk0, blk1) of the rollout.  hist (H, 5) the common history (row 0 = x_t, its action slot
// unused), act (K, T, 2), out (3, K, T + 1) vx, vy, r with column 0 = x_t.
template <class T>
static void run_blocks(const Model<T>& m, const Net<T>& net, const T* hist, const T* act, T* out,
                       int K, int Tn, int blk0, int blk1) {
  const int B = m.I[I_BLOCK], Hn = m.I[I_H], nin = Hn * 5;
  int wmax = 0;
  for (int l = 0; l <= net.nl; ++l) wmax = std::max(wmax, net.width[l]);
  std::vector<T> x((size_t)nin * B), xn((size_t)nin * B), b0v((size_t)wmax * B), b1v((size_t)wmax * B),
      z((size_t)std::max(9, wmax) * B), nx(3 * (size_t)B), caf(B), car(B), cd(B);
  const size_t stride = (size_t)Tn + 1;
  for (int blk = blk0; blk < blk1; ++blk) {
    const int k0 = blk * B;
    for (int j = 0; j < Hn; ++j)
      for (int f = 0; f < 5; ++f)
        for (int b = 0; b < B; ++b) x[(j * 5 + f) * B + b] = hist[j * 5 + f];
    for (int b = 0; b < B; ++b) {
      caf[b] = m.P[P_CARRY_AF]; car[b] = m.P[P_CARRY_AR]; cd[b] = m.P[P_CARRY_D];
      int k = std::min(k0 + b, K - 1);
      if (k0 + b < K)
        for (int c = 0; c < 3; ++c) out[(size_t)c * K * stride + (size_t)k * stride] = hist[c];
    }
    for (int t = 0; t < Tn; ++t) {
      if (t > 0) {   // shift the window one step older, the new state on top
        std::memmove(x.data() + 5 * B, x.data(), sizeof(T) * (size_t)(nin - 5) * B);
        std::memcpy(x.data(), nx.data(), sizeof(T) * 3 * (size_t)B);
      }
      for (int b = 0; b < B; ++b) {
        int k = std::min(k0 + b, K - 1);      // padding lanes repeat the last sample
        x[3 * B + b] = act[((size_t)k * Tn + t) * 2];
        x[4 * B + b] = act[((size_t)k * Tn + t) * 2 + 1];
      }
      mlp(net, x.data(), xn.data(), b0v.data(), b1v.data(), z.data(), B);
      physics(m, x.data(), z.data(), nx.data(), caf.data(), car.data(), cd.data(), B);
      for (int b = 0; b < B && k0 + b < K; ++b)
        for (int c = 0; c < 3; ++c) out[(size_t)c * K * stride + (size_t)(k0 + b) * stride + t + 1] = nx[c * B + b];
    }
  }
}

template <class T>
static int rollout(const int* I, const double* P, const int* widths, const void* const* weights,
                   const void* const* biases, const void* mean, const void* std_, const void* hist,
                   const void* act, void* out, int K, int Tn) {
  Model<T> m;
  m.I = I;
  for (int i = 0; i < P_SIZE; ++i) m.P[i] = (T)P[i];
  Net<T> net;
  net.nl = I[I_NLAYERS];
  net.width = widths;
  net.w = (const T* const*)weights;
  net.b = (const T* const*)biases;
  net.mean = (const T*)mean;
  net.std = (const T*)std_;
  const int B = I[I_BLOCK];
  if (B <= 0 || B % VT<T>::W != 0 || K < 1 || Tn < 1) return 1;
  const int nblk = (K + B - 1) / B;
  const int nt = std::max(1, std::min(I[I_THREADS], nblk));
  if (nt == 1) {
    run_blocks(m, net, (const T*)hist, (const T*)act, (T*)out, K, Tn, 0, nblk);
    return 0;
  }
  std::vector<std::thread> pool;
  for (int i = 1; i < nt; ++i)
    pool.emplace_back([&, i] { run_blocks(m, net, (const T*)hist, (const T*)act, (T*)out, K, Tn,
                                          nblk * i / nt, nblk * (i + 1) / nt); });
  run_blocks(m, net, (const T*)hist, (const T*)act, (T*)out, K, Tn, 0, nblk / nt);
  for (auto& th : pool) th.join();
  return 0;
}

extern "C" {
int dpm_fast_layout(int* sizes) { sizes[0] = P_SIZE; sizes[1] = I_SIZE; sizes[2] = P_KEEP0; sizes[3] = P_COEF; return 0; }

int dpm_fast_has_sleef() {
#if defined(__AVX2__)
  return Sleef_atanf8_u10avx2 != nullptr && Sleef_sinf8_u10avx2 != nullptr && Sleef_atand4_u10avx2 != nullptr;
#else
  return 0;
#endif
}

int dpm_fast_rollout(int f64, const int* I, const double* P, const int* widths, const void* const* weights,
                     const void* const* biases, const void* mean, const void* std_, const void* hist,
                     const void* act, void* out, int K, int Tn) {
  return f64 ? rollout<double>(I, P, widths, weights, biases, mean, std_, hist, act, out, K, Tn)
             : rollout<float>(I, P, widths, weights, biases, mean, std_, hist, act, out, K, Tn);
}
}
