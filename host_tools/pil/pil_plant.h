/* What the PIL harness (pil.c) needs from a plant: written per model by host_tools/pil/plant.py
 * into pil_plant.c from the model's (or its scenario's) plant and its I/O map. */
#ifndef LNOC_PIL_PLANT_H
#define LNOC_PIL_PLANT_H

enum { PIL_ENCODER = 1, PIL_ANALOG, PIL_DIGITAL };
enum { PIL_HBRIDGE = 1, PIL_UNIPOLAR };

/* encoder: count = floor((v - offset) * a / b); analog: (v - offset) / a volts on ADC channel
 * `channel`, b = vref (code min(floor(1024 volts / vref), 1023)); digital: pin (pin_addr, bit) high
 * when v >= (low + high) / 2. */
typedef struct {
    int kind;
    double a, b, offset;
    int channel;
    char port;
    unsigned pin_addr, bit;
    double low, high;
} pil_input_t;

/* PWM value: OCR at `ocr` while bit `com_bit` of TCCR0A is set, else 255 * the pin level
 * (pwm_port, pwm_bit); H-bridge sign from the direction pins (same level: 0). */
typedef struct {
    int kind;
    double full;        /* v_supply or full_scale */
    unsigned ocr, com_bit, pwm_port, pwm_bit, dir1_port, dir1_bit, dir2_port, dir2_bit;
} pil_output_t;

extern const int pil_nx, pil_nu, pil_ny, pil_ns;
extern const double pil_x0[];
extern const char *const pil_kind;
extern const pil_input_t pil_inputs[];
extern const pil_output_t pil_outputs[];

/* one RK4 step of dt seconds with `applied` held */
void pil_plant_advance(double *x, const double *applied, double dt);
/* what each sensor measures (controller input order), before the peripheral */
void pil_plant_truth(const double *x, double *s);
/* the plant's outputs y (the references' order) */
void pil_plant_output(const double *x, double *y);

#endif
