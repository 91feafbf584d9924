#include <math.h>

#include "motor.h"

double motor_pwm_voltage(const motor_params_t *p, int value, int sign)
{
    return sign * p->v_supply * value / 255.0;
}

double motor_dead_zone(const motor_params_t *p, double u_pwm)
{
    double mag = fabs(u_pwm) - p->u_dz;
    if (mag <= 0.0) return 0.0;
    return u_pwm > 0.0 ? mag : -mag;
}

static void deriv(const motor_params_t *p, double omega, double u_eff, double *dtheta, double *domega)
{
    *dtheta = omega;
    *domega = -p->c1 * omega + p->c2 * u_eff + p->c3 - p->tau_c * tanh(omega / p->omega_s);
}

void motor_rk4(const motor_params_t *p, motor_state_t *x, double u, double dt)
{
    double k1t, k1w, k2t, k2w, k3t, k3w, k4t, k4w;
    deriv(p, x->omega, u, &k1t, &k1w);
    deriv(p, x->omega + 0.5 * dt * k1w, u, &k2t, &k2w);
    deriv(p, x->omega + 0.5 * dt * k2w, u, &k3t, &k3w);
    deriv(p, x->omega + dt * k3w, u, &k4t, &k4w);
    x->theta += dt / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
    x->omega += dt / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
}

long motor_count(const motor_params_t *p, const motor_state_t *x)
{
    return (long)floor(x->theta * (double)p->cpr / (2.0 * M_PI));
}
