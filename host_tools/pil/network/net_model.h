/* What the ten-board harness (net_pil.c) needs of the model: written per model by
 * host_tools/pil/network/build.py into net_model.c (agents, graph, plants from sympy). */
#ifndef LNOC_NET_MODEL_H
#define LNOC_NET_MODEL_H

#define NET_MAX_AGENTS 32
#define NET_MAX_SIGMA 8
#define NET_MAX_DEG 16

extern const int net_n, net_sigma;   /* net_sigma = NET_SIGMA of the harness's net_config.h */
extern const double net_h;
extern const int net_deg[];
extern const int net_nb[][NET_MAX_DEG];          /* 1-based agent numbers, ascending */
extern const double net_x0[][NET_MAX_SIGMA];
/* Agent i's plant (0-based): dx = [x', x'', .., omega . phi(x) + (b . varphi(x)) u]. */
void net_rhs(int i, const double *x, double u, double *dx);

#endif
