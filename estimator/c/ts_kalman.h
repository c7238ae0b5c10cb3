/* The Kalman filter's steps (thesis 2.6.1), for a state of n <= TS_MAX_STATES, matrices row-major:
 *
 *     x = Ad x + Bd u                          (P1)
 *     P = Ad P Ad^T + Gd Q Gd^T                (P2)   (GQG = Gd Q Gd^T, precomputed)
 *     s = c^T P c + r,  k = P c / s            (C1')  one scalar measurement
 *     x = x + k nu                             (C2')
 *     P = P - k (P c)^T                        (C3')
 *
 * Every sum runs in index order from 0.0, so the same inputs give the same bits as
 * estimator/kalman.py's reference order on any IEEE machine (no fused multiply-add: build with
 * -ffp-contract=off). No heap: callers own every buffer. */
#ifndef TS_KALMAN_H
#define TS_KALMAN_H

#include "ts_real.h"

#define TS_MAX_STATES 16

/* (P1)-(P2) without input into x_out, P_out; AP is n x n scratch */
void ts_predict_into(long n, const ts_real *x, const ts_real *P, const ts_real *Ad, const ts_real *GQG,
                     ts_real *x_out, ts_real *P_out, ts_real *AP);
/* (P1)-(P2) with input u (m inputs, Bd n x m; m = 0: none) */
void ts_predict(long n, long m, const ts_real *x, const ts_real *P, const ts_real *Ad, const ts_real *GQG,
                const ts_real *Bd, const ts_real *u, ts_real *x_out, ts_real *P_out, ts_real *AP);
/* P c into Pc; returns s = c^T P c + r (C1') */
ts_real ts_innovation_variance(long n, const ts_real *P, const ts_real *c, ts_real r, ts_real *Pc);
/* c^T x, summed in index order */
ts_real ts_dot(long n, const ts_real *c, const ts_real *x);
/* (C1')-(C3') on x and P themselves */
void ts_update_in_place(long n, ts_real *x, ts_real *P, ts_real nu, ts_real s, const ts_real *Pc);
/* (C1')-(C3') into x_out, P_out, and the gain into k_out */
void ts_update(long n, const ts_real *x, const ts_real *P, ts_real nu, ts_real s, const ts_real *Pc,
               ts_real *x_out, ts_real *P_out, ts_real *k_out);

#endif
