/* The Kalman filter's steps: see ts_kalman.h. */
#include "ts_kalman.h"

/* Every loop below is written once, for any n, and inlined into a switch on n whose cases are the
 * models' sizes (estimator/models.py: 2 to 5 states) as constants. There the compiler unrolls the
 * loops (a 4-state predict: 730 instructions on x86-64 instead of 1650), and each sum keeps its
 * order, so the bits are the general loop's. Other sizes take the general loop. */
#define TS_INLINE static inline __attribute__((always_inline))
#define TS_SIZES(call)                                                                                               \
    switch (n) {                                                                                                     \
    case 2: call(2); break;                                                                                          \
    case 3: call(3); break;                                                                                          \
    case 4: call(4); break;                                                                                          \
    case 5: call(5); break;                                                                                          \
    default: call(n); break;                                                                                         \
    }

TS_INLINE void mat_vec(long rows, long cols, const ts_real *M, const ts_real *v, ts_real *out)
{
#pragma GCC unroll 16
    for (long i = 0; i < rows; i++) {
        ts_real acc = R(0.0);
#pragma GCC unroll 16
        for (long j = 0; j < cols; j++)
            acc += M[i * cols + j] * v[j];
        out[i] = acc;
    }
}

/* out = A B (n x n each), or A B^T when b_transposed (a constant where inlined) */
TS_INLINE void mat_mat(long n, const ts_real *A, const ts_real *B, int b_transposed, ts_real *out)
{
    for (long i = 0; i < n; i++)
#pragma GCC unroll 16
        for (long j = 0; j < n; j++) {
            ts_real acc = R(0.0);
            if (b_transposed) {
#pragma GCC unroll 16
                for (long k = 0; k < n; k++)
                    acc += A[i * n + k] * B[j * n + k];
            } else {
#pragma GCC unroll 16
                for (long k = 0; k < n; k++)
                    acc += A[i * n + k] * B[k * n + j];
            }
            out[i * n + j] = acc;
        }
}

TS_INLINE void predict_n(long n, const ts_real *x, const ts_real *P, const ts_real *Ad, const ts_real *GQG,
                         ts_real *x_out, ts_real *P_out, ts_real *AP)
{
    mat_vec(n, n, Ad, x, x_out);
    mat_mat(n, Ad, P, 0, AP);
    mat_mat(n, AP, Ad, 1, P_out);
    for (long i = 0; i < n * n; i++)
        P_out[i] = P_out[i] + GQG[i];
}

void ts_predict_into(long n, const ts_real *x, const ts_real *P, const ts_real *Ad, const ts_real *GQG,
                     ts_real *x_out, ts_real *P_out, ts_real *AP)
{
#define PREDICT(size) predict_n(size, x, P, Ad, GQG, x_out, P_out, AP)
    TS_SIZES(PREDICT)
#undef PREDICT
}

void ts_predict(long n, long m, const ts_real *x, const ts_real *P, const ts_real *Ad, const ts_real *GQG,
                const ts_real *Bd, const ts_real *u, ts_real *x_out, ts_real *P_out, ts_real *AP)
{
    ts_predict_into(n, x, P, Ad, GQG, x_out, P_out, AP);
    if (m > 0) {
        ts_real Bu[TS_MAX_STATES];
        mat_vec(n, m, Bd, u, Bu);
        for (long i = 0; i < n; i++)
            x_out[i] = x_out[i] + Bu[i];
    }
}

TS_INLINE ts_real dot_n(long n, const ts_real *c, const ts_real *x)
{
    ts_real acc = R(0.0);
#pragma GCC unroll 16
    for (long i = 0; i < n; i++)
        acc += c[i] * x[i];
    return acc;
}

ts_real ts_dot(long n, const ts_real *c, const ts_real *x)
{
    ts_real acc;
#define DOT(size) acc = dot_n(size, c, x)
    TS_SIZES(DOT)
#undef DOT
    return acc;
}

ts_real ts_innovation_variance(long n, const ts_real *P, const ts_real *c, ts_real r, ts_real *Pc)
{
    ts_real s;
#define VARIANCE(size) (mat_vec(size, size, P, c, Pc), s = dot_n(size, c, Pc) + r)
    TS_SIZES(VARIANCE)
#undef VARIANCE
    return s;
}

TS_INLINE void update_in_place_n(long n, ts_real *x, ts_real *P, ts_real nu, ts_real s, const ts_real *Pc)
{
#pragma GCC unroll 16
    for (long i = 0; i < n; i++) {
        ts_real k = Pc[i] / s;
        x[i] = x[i] + k * nu;
#pragma GCC unroll 16
        for (long j = 0; j < n; j++)
            P[i * n + j] = P[i * n + j] - k * Pc[j];
    }
}

void ts_update_in_place(long n, ts_real *x, ts_real *P, ts_real nu, ts_real s, const ts_real *Pc)
{
#define UPDATE(size) update_in_place_n(size, x, P, nu, s, Pc)
    TS_SIZES(UPDATE)
#undef UPDATE
}

void ts_update(long n, const ts_real *x, const ts_real *P, ts_real nu, ts_real s, const ts_real *Pc,
               ts_real *x_out, ts_real *P_out, ts_real *k_out)
{
    for (long i = 0; i < n; i++) {
        k_out[i] = Pc[i] / s;
        x_out[i] = x[i] + k_out[i] * nu;
        for (long j = 0; j < n; j++)
            P_out[i * n + j] = P[i * n + j] - k_out[i] * Pc[j];
    }
}
