/* The Kalman filter's steps: see ts_kalman.h. */
#include "ts_kalman.h"

static void mat_vec(long rows, long cols, const ts_real *M, const ts_real *v, ts_real *out)
{
    for (long i = 0; i < rows; i++) {
        ts_real acc = R(0.0);
        for (long j = 0; j < cols; j++)
            acc += M[i * cols + j] * v[j];
        out[i] = acc;
    }
}

/* out = A B (n x n each), or A B^T when b_transposed */
static void mat_mat(long n, const ts_real *A, const ts_real *B, int b_transposed, ts_real *out)
{
    for (long i = 0; i < n; i++)
        for (long j = 0; j < n; j++) {
            ts_real acc = R(0.0);
            if (b_transposed)
                for (long k = 0; k < n; k++)
                    acc += A[i * n + k] * B[j * n + k];
            else
                for (long k = 0; k < n; k++)
                    acc += A[i * n + k] * B[k * n + j];
            out[i * n + j] = acc;
        }
}

void ts_predict_into(long n, const ts_real *x, const ts_real *P, const ts_real *Ad, const ts_real *GQG,
                     ts_real *x_out, ts_real *P_out, ts_real *AP)
{
    mat_vec(n, n, Ad, x, x_out);
    mat_mat(n, Ad, P, 0, AP);
    mat_mat(n, AP, Ad, 1, P_out);
    for (long i = 0; i < n * n; i++)
        P_out[i] = P_out[i] + GQG[i];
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

ts_real ts_dot(long n, const ts_real *c, const ts_real *x)
{
    ts_real acc = R(0.0);
    for (long i = 0; i < n; i++)
        acc += c[i] * x[i];
    return acc;
}

ts_real ts_innovation_variance(long n, const ts_real *P, const ts_real *c, ts_real r, ts_real *Pc)
{
    mat_vec(n, n, P, c, Pc);
    return ts_dot(n, c, Pc) + r;
}

void ts_update_in_place(long n, ts_real *x, ts_real *P, ts_real nu, ts_real s, const ts_real *Pc)
{
    for (long i = 0; i < n; i++) {
        ts_real k = Pc[i] / s;
        x[i] = x[i] + k * nu;
        for (long j = 0; j < n; j++)
            P[i * n + j] = P[i * n + j] - k * Pc[j];
    }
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
