/* H-bridge drive: 8-bit PWM on OC0A plus two direction pins. */
#ifndef LNOC_DRIVE_H
#define LNOC_DRIVE_H
#include <stdint.h>

void drive_init(void);            /* motor off: PWM pin low, both direction pins low */
void drive_off(void);
/* Applies u volts, already finite; saturates to +-limit first, then
 * value = floor(255 * |u| / V_SUPPLY).  Returns the applied (saturated) voltage. */
float drive_apply(float u, float limit);
uint8_t drive_pwm_value(void);

#endif
