/* The reference DC motor of docs/reference-motor.md, in double. */
#ifndef LNOC_PIL_MOTOR_H
#define LNOC_PIL_MOTOR_H

typedef struct {
    double c1, c2, c3, tau_c, omega_s, u_dz, v_supply;
    long cpr;
} motor_params_t;

typedef struct { double theta, omega; } motor_state_t;

/* Defined by the C plant code host_tools/sil/cloop_plant.py writes, from the Python
 * ReferenceDCMotor (host_tools/sil/plants.py), where each constant is written once. */
extern const motor_params_t motor_reference_params;

/* Average voltage of an 8-bit PWM value with direction sign (+1, -1 or 0). */
double motor_pwm_voltage(const motor_params_t *p, int value, int sign);
/* Voltage after the driver's dead-zone. */
double motor_dead_zone(const motor_params_t *p, double u_pwm);
/* One classical RK4 step of dt seconds with the effective voltage held. */
void motor_rk4(const motor_params_t *p, motor_state_t *x, double u_eff, double dt);
/* Encoder count floor(theta * CPR / 2 pi). */
long motor_count(const motor_params_t *p, const motor_state_t *x);

#endif
