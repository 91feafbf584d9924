/* The cost probe: the float routines of libgcc and avr-libc's libm timed on the simulated
 * ATmega328P, each over its input range, and the firmware's ADC conversion.  Run by
 * `python -m host_tools.pil.costs`, which builds it, runs it in simavr and writes the maxima
 * into lnoc_codegen/data/uno.json (the table lnoc_codegen/budget.py prices a step with).
 *
 * Timer1 counts CPU cycles (prescaler 1).  A routine's cost is the cycles of
 * `r = f(a, b)` on volatile operands minus those of `r = a` (the loads and the store):
 * the call, the routine and its return, as avr-facts.md counts them.  Interrupts are off.
 * Operands come from a fixed-seed xorshift: each range is sampled log-uniformly in
 * magnitude with both signs where the routine takes them, plus the edge points.
 *
 * Output (UART0, 1 Mbaud): one line per routine, "name n min max mean argmax_a argmax_b",
 * then "end". */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#define SAMPLES 600u

static volatile float va, vb, vr;
static volatile int32_t vi;
static volatile uint16_t vu;
static uint32_t seed = 0x2545F491ul;

static int put(char c, FILE *f)
{
    (void)f;
    while (!(UCSR0A & _BV(UDRE0))) { }
    UDR0 = (uint8_t)c;
    return 0;
}
static FILE uart = FDEV_SETUP_STREAM(put, NULL, _FDEV_SETUP_WRITE);

static uint32_t xorshift(void)
{
    seed ^= seed << 13;
    seed ^= seed >> 17;
    seed ^= seed << 5;
    return seed;
}

/* uniform in [0, 1) */
static float unit(void) { return (float)(xorshift() >> 8) * (1.0f / 16777216.0f); }

/* log-uniform magnitude in [lo, hi] (lo > 0), negative with probability `neg` (0 or 0.5) */
static float draw(float lo, float hi, uint8_t signed_)
{
    float m = expf(logf(lo) + unit() * (logf(hi) - logf(lo)));
    return (signed_ && (xorshift() & 1u)) ? -m : m;
}

typedef struct {
    uint16_t min, max;
    uint32_t sum, n;
    float arg_a, arg_b;
} stat_t;

static void take(stat_t *s, uint16_t c, float a, float b)
{
    if (c < s->min) s->min = c;
    if (c > s->max) { s->max = c; s->arg_a = a; s->arg_b = b; }
    s->sum += c;
    s->n++;
}

static void report(const char *name, const stat_t *s, int16_t overhead)
{
    printf("%s %lu %d %d %ld %e %e\n", name, (unsigned long)s->n, (int)s->min - overhead,
           (int)s->max - overhead, (long)(s->sum / s->n) - overhead, (double)s->arg_a, (double)s->arg_b);
}

/* TIMED(expr): cycles of `expr` with the operands loaded from va, vb first */
#define TIMED(stmt) ({ uint16_t t0_ = TCNT1; stmt; uint16_t t1_ = TCNT1; (uint16_t)(t1_ - t0_); })

enum { ADD, SUB, MUL, DIV, LT, GT, LE, GE, EQ, I2F, U2F, F2I, SQRT, EXP, LOG, SIN, COS, TANH, ATAN2, POW, SIN_ANY, COS_ANY,
       N_OPS };
static const char *const names[N_OPS] = {
    [ADD] = "add", [SUB] = "sub", [MUL] = "mul", [DIV] = "div", [LT] = "cmp_lt", [GT] = "cmp_gt",
    [LE] = "cmp_le", [GE] = "cmp_ge", [EQ] = "cmp_eq", [I2F] = "int_to_float", [U2F] = "uint_to_float",
    [F2I] = "float_to_int", [SQRT] = "sqrt", [EXP] = "exp", [LOG] = "log", [SIN] = "sin", [COS] = "cos",
    [TANH] = "tanh", [ATAN2] = "atan2", [POW] = "pow", [SIN_ANY] = "sin_any", [COS_ANY] = "cos_any"};

static uint16_t run(uint8_t op)
{
    switch (op) {
    case ADD: return TIMED(vr = va + vb);
    case SUB: return TIMED(vr = va - vb);
    case MUL: return TIMED(vr = va * vb);
    case DIV: return TIMED(vr = va / vb);
    case LT: return TIMED(vr = va < vb);
    case GT: return TIMED(vr = va > vb);
    case LE: return TIMED(vr = va <= vb);
    case GE: return TIMED(vr = va >= vb);
    case EQ: return TIMED(vr = va == vb);
    case I2F: return TIMED(vr = (float)vi);
    case U2F: return TIMED(vr = (float)vu);
    case F2I: return TIMED(vi = (int32_t)va);
    case SQRT: return TIMED(vr = sqrtf(va));
    case EXP: return TIMED(vr = expf(va));
    case LOG: return TIMED(vr = logf(va));
    case SIN: case SIN_ANY: return TIMED(vr = sinf(va));
    case COS: case COS_ANY: return TIMED(vr = cosf(va));
    case TANH: return TIMED(vr = tanhf(va));
    case ATAN2: return TIMED(vr = atan2f(va, vb));
    default: return TIMED(vr = powf(va, vb));
    }
}

/* the same loads and store, no operation: subtracted */
static uint16_t overhead(uint8_t op)
{
    switch (op) {
    case I2F: return TIMED({ int32_t i_ = vi; vi = i_; });   /* a 4-byte load and a 4-byte store */
    case U2F: return TIMED({ uint16_t u_ = vu; vi = (int32_t)u_; });
    case F2I: return TIMED({ float a_ = va; vr = a_; });
    case SQRT: case EXP: case LOG: case SIN: case COS: case TANH: case SIN_ANY: case COS_ANY: return TIMED(vr = va);
    default: return TIMED({ float a_ = va; float b_ = vb; (void)b_; vr = a_; });
    }
}

/* operands of one sample of `op`; k counts the samples (the first few are edge points) */
static void operands(uint8_t op, uint16_t k)
{
    static const float edge[] = {0.0f, -0.0f, 1.0f, -1.0f, 1e-30f, 1e30f, 3.4e38f, 1.2e-38f};
    float a = draw(1e-12f, 1e12f, 1), b = draw(1e-12f, 1e12f, 1);
    if (k < 8u * 8u && op <= EQ) {   /* every pair of edge points */
        a = edge[k / 8u];
        b = edge[k % 8u];
    } else if (op <= SUB && (k & 3u) == 0) {   /* near cancellation: the longest normalisation */
        b = (op == ADD ? -a : a) * (1.0f + draw(1e-7f, 1e-1f, 1));
    }
    switch (op) {
    case I2F: vi = (int32_t)xorshift() >> (xorshift() & 31u); return;
    case U2F: vu = (uint16_t)(xorshift() >> (xorshift() & 15u)); return;
    case F2I: a = draw(1e-6f, 2.1e9f, 1); break;
    case SQRT: a = k < 2 ? (float)k : draw(1e-30f, 1e30f, 0); break;
    case EXP: a = k < 4 ? (float[]){0.0f, -87.0f, 88.0f, -104.0f}[k] : (unit() * 2.0f - 1.0f) * 88.0f; break;
    case LOG: a = k < 3 ? (float[]){1.0f, 1e-38f, 3e38f}[k] : draw(1e-30f, 1e30f, 0); break;
    /* sin, cos: |x| <= 1e5 rad (a float there has a 0.008 rad step: beyond, the argument has lost its
     * meaning); sin_any, cos_any: every float, for the record */
    case SIN: case COS: a = draw(1e-8f, 1e5f, 1); break;
    case SIN_ANY: case COS_ANY: a = draw(1e-8f, 3e38f, 1); break;
    case TANH: a = draw(1e-8f, 30.0f, 1); break;
    case ATAN2: a = draw(1e-10f, 1e10f, 1); b = draw(1e-10f, 1e10f, 1); break;
    case POW: a = draw(1e-6f, 1e6f, 0); b = (unit() * 2.0f - 1.0f) * 6.0f; break;
    default: break;
    }
    va = a;
    vb = b;
}

#define ADC_SAMPLES 64u

int main(void)
{
    UCSR0A = _BV(U2X0);
    UBRR0 = 1;   /* 1 Mbaud */
    UCSR0B = _BV(TXEN0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    stdout = &uart;
    TCCR1A = 0;
    TCCR1B = _BV(CS10);
    for (uint8_t op = 0; op < N_OPS; op++) {
        stat_t s = {0xFFFF, 0, 0, 0, 0, 0}, o = {0xFFFF, 0, 0, 0, 0, 0};
        for (uint16_t k = 0; k < SAMPLES; k++) {
            operands(op, k);
            take(&o, overhead(op), 0, 0);
            uint16_t c = run(op);
            take(&s, c, va, vb);
        }
        report(names[op], &s, (int16_t)o.min);
    }
    /* the firmware's adc_read (firmware/adc.c): one single conversion at the ADC clock of
     * F_CPU / 128, started and waited for; the first after enabling takes 25 ADC clocks */
    ADMUX = _BV(REFS0);
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    stat_t s = {0xFFFF, 0, 0, 0, 0, 0};
    for (uint16_t k = 0; k < ADC_SAMPLES; k++) {
        uint8_t ch = (uint8_t)(k % 6u);
        uint16_t c = TIMED({
            ADMUX = (uint8_t)(_BV(REFS0) | ch);
            ADCSRA |= _BV(ADSC);
            while (ADCSRA & _BV(ADSC)) { }
            vu = ADC;
        });
        if (k) take(&s, c, ch, 0);   /* not the first (the extended conversion, once at start-up) */
        for (uint8_t d = 0; d < (uint8_t)(k * 7u); d++) __asm__ __volatile__("nop");   /* a varying phase */
    }
    report("adc_read", &s, 0);
    printf("end\n");
    cli();
    sleep_cpu();
    return 0;
}
