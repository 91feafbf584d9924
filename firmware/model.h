/* Glue to the generated controller: the Makefile passes -DLNOC_MODEL=dc_motor and
 * -DLNOC_MODEL_UC=DC_MOTOR, -DLNOC_MODEL_HEADER=dc_motor.h, and GEN_DIR on the include path. */
#ifndef LNOC_MODEL_GLUE_H
#define LNOC_MODEL_GLUE_H

#define LNOC_STR_(x) #x
#define LNOC_STR(x) LNOC_STR_(x)
#define LNOC_CAT_(a, b) a##b
#define LNOC_CAT(a, b) LNOC_CAT_(a, b)

#include LNOC_STR(LNOC_MODEL_HEADER)   /* -DLNOC_MODEL_HEADER=dc_motor.h */

#define M_(suffix) LNOC_CAT(LNOC_MODEL, suffix)       /* M_(_step) -> dc_motor_step */
#define MU_(suffix) LNOC_CAT(LNOC_MODEL_UC, suffix)   /* MU_(_U_MAX) -> DC_MOTOR_U_MAX */

typedef M_(_state_t) model_state_t;
typedef M_(_inputs_t) model_inputs_t;
typedef M_(_outputs_t) model_outputs_t;

#endif
