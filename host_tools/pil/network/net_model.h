/* What the PIL harness (net_pil.c) needs of the model: written per model by
 * host_tools/pil/network/build.py into net_model.c (boards, graph, plants and sensors from sympy). */
#ifndef LNOC_NET_MODEL_H
#define LNOC_NET_MODEL_H

#define NET_MAX_AGENTS 32
#define NET_MAX_STATE 8
#define NET_MAX_IN 16
#define NET_MAX_OUT 16
#define NET_MAX_DEG 16

/* plant states; the floats of a sensor frame (= NET_N_IN) and of a board's outputs (= NET_N_OUT) */
extern const int net_n, net_n_state, net_n_in, net_n_out;
extern const double net_h;
extern const int net_deg[];
extern const int net_nb[][NET_MAX_DEG];          /* 1-based board numbers, ascending */
extern const double net_x0[][NET_MAX_STATE];
/* Board i's plant (0-based): dx = f(x, u), u the outputs of its last frame (held). */
void net_rhs(int i, const double *x, const double *u, double *dx);
/* Board i's sensors: y (net_n_in values) from its plant at plant time t (tick k at t = k h). */
void net_sense(int i, double t, const double *x, double *y);

#endif
