/* Glue to the generated controller: the Makefile passes -DLNOC_MODEL=mymodel and
 * -DLNOC_MODEL_UC=MYMODEL, -DLNOC_MODEL_HEADER=mymodel.h, and GEN_DIR on the include path. */
#ifndef LNOC_MODEL_GLUE_H
#define LNOC_MODEL_GLUE_H

#define LNOC_STR_(x) #x
#define LNOC_STR(x) LNOC_STR_(x)
#define LNOC_CAT_(a, b) a##b
#define LNOC_CAT(a, b) LNOC_CAT_(a, b)

#include LNOC_STR(LNOC_MODEL_HEADER)   /* -DLNOC_MODEL_HEADER=mymodel.h */

#define M_(suffix) LNOC_CAT(LNOC_MODEL, suffix)       /* M_(_step) -> mymodel_step */
#define MU_(suffix) LNOC_CAT(LNOC_MODEL_UC, suffix)   /* MU_(_U_MAX) -> MYMODEL_U_MAX */

typedef M_(_state_t) model_state_t;
typedef M_(_inputs_t) model_inputs_t;
typedef M_(_outputs_t) model_outputs_t;

#endif
