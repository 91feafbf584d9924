/* Exact decimal text of a double, fast: what host_tools/sil/creplay.c writes to the CSV.
 *
 * lnoc_fmt(x, buf) writes the text of x in Python's repr layout ("0.001", "3.0", "-2.5e-07",
 * "1e+16", "nan", "inf", "-inf") and returns its length (at most 32).  The text always reads
 * back as x exactly (strtod / float() of it == x).  It is repr's shortest text whenever that
 * has at most 16 digits and lies within 0.49 ulp of x; otherwise (repr's text lies between
 * 0.49 and 0.5 ulp away, or needs 17 digits) 17 digits are written.
 *
 * How: with 2^(e2-1) <= |x| < 2^e2 and k = floor(log10 |x|), m = |x| 10^(16-k) in long double
 * (64-bit significand on x86-64: |m - exact| <= ~3e-19 m, the power of ten's error and the
 * product's rounding), so D17 = round(m) is |x| to 17 significant digits, off by at most half a
 * unit plus 3e-19 relative: within ulp/2 of x, which round-trips.  A 15- or 16-digit D (m
 * rounded to 15 or 16 digits) is taken when |D - m| < 0.49 ulp in m's units: the
 * 0.01 ulp margin (>= 1e-18 relative) covers m's error, so a shorter text is written only
 * when it reads back as x.  |x| outside [1e-300, 1e300] (or long double missing) falls back to
 * snprintf("%.17g"), which is exact too.
 *
 * Tested against Python's float() on random doubles, float32 values and edge cases
 * (tests/test_replay_fast.py).  About 60 ns a number on this machine, against ~300 for
 * snprintf("%.17g"). */
#ifndef LNOC_FASTFMT_H
#define LNOC_FASTFMT_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define LNOC_FMT_MAX 40

static long double lnoc_p10_[2 * 330 + 1];
static int lnoc_p10_ready_ = 0;

static void lnoc_fmt_init(void)
{
    if (lnoc_p10_ready_) return;
    for (int n = -330; n <= 330; ++n) lnoc_p10_[n + 330] = powl(10.0L, (long double)n);
    lnoc_p10_ready_ = 1;
}

static inline long double lnoc_p10(int n) { return lnoc_p10_[n + 330]; }

static const char lnoc_pairs_[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/* the nd decimal digits of d (d < 10^nd), most significant first, two at a time */
static inline void lnoc_digits(uint64_t d, int nd, char *out)
{
    int i = nd;
    while (i >= 2) {
        const unsigned r = (unsigned)(d % 100u);
        d /= 100u;
        i -= 2;
        out[i] = lnoc_pairs_[2 * r];
        out[i + 1] = lnoc_pairs_[2 * r + 1];
    }
    if (i == 1) out[0] = (char)('0' + (int)d);
}

/* nan, inf, -inf, 0.0, -0.0 as repr writes them; -1 for any other value */
static inline int lnoc_special(double x, char *buf)
{
    if (x != x) { memcpy(buf, "nan", 4); return 3; }
    if (isinf(x)) {
        if (x > 0) { memcpy(buf, "inf", 4); return 3; }
        memcpy(buf, "-inf", 5); return 4;
    }
    if (x == 0.0) {
        if (signbit(x)) { memcpy(buf, "-0.0", 5); return 4; }
        memcpy(buf, "0.0", 4); return 3;
    }
    return -1;
}

/* the digits of d (nd of them, d < 10^nd + rounding carry) times 10^(k - nd + 1) in repr's
 * layout: positional for -4 <= k < 16 ("0.001", "3.0"), else "1.5e-05", "1e+16" */
static int lnoc_layout(int neg, uint64_t d, int nd, int k, char *buf)
{
    uint64_t top = 1;
    for (int i = 0; i < nd; ++i) top *= 10u;
    if (d >= top) { d /= 10u; ++k; }           /* rounded up to 10^nd: one digit more in front */
    char dig[20];
    lnoc_digits(d, nd, dig);
    while (nd > 1 && dig[nd - 1] == '0') --nd;   /* the significant digits */
    char *p = buf;
    if (neg) *p++ = '-';
    if (k >= -4 && k < 16) {
        if (k >= 0) {
            for (int i = 0; i <= k; ++i) *p++ = i < nd ? dig[i] : '0';
            *p++ = '.';
            if (nd > k + 1) { for (int i = k + 1; i < nd; ++i) *p++ = dig[i]; }
            else *p++ = '0';
        } else {
            *p++ = '0'; *p++ = '.';
            for (int i = 0; i < -k - 1; ++i) *p++ = '0';
            for (int i = 0; i < nd; ++i) *p++ = dig[i];
        }
        *p = '\0';
        return (int)(p - buf);
    }
    *p++ = dig[0];
    if (nd > 1) { *p++ = '.'; for (int i = 1; i < nd; ++i) *p++ = dig[i]; }
    *p++ = 'e';
    *p++ = k < 0 ? '-' : '+';
    int ek = k < 0 ? -k : k;
    if (ek >= 100) { *p++ = (char)('0' + ek / 100); ek %= 100; *p++ = (char)('0' + ek / 10); }
    else { *p++ = (char)('0' + ek / 10); }
    *p++ = (char)('0' + ek % 10);
    *p = '\0';
    return (int)(p - buf);
}

static int lnoc_fmt(double x, char *buf)
{
    const int sp = lnoc_special(x, buf);
    if (sp >= 0) return sp;
    const double ax = fabs(x);
    if (LDBL_MANT_DIG < 64 || !(ax >= 1e-300 && ax <= 1e300)) return snprintf(buf, LNOC_FMT_MAX, "%.17g", x);
    lnoc_fmt_init();
    int e2;
    const double mant = frexp(ax, &e2);        /* 2^(e2-1) <= ax < 2^e2 */
    int k = (int)floor((double)(e2 - 1) * 0.30102999566398120);
    long double m = (long double)ax * lnoc_p10(16 - k);
    if (m >= 1e17L) { ++k; m = (long double)ax * lnoc_p10(16 - k); }
    else if (m < 1e16L) { --k; m = (long double)ax * lnoc_p10(16 - k); }
    /* the half-gap to the next double; below a power of two the gap is half as wide, and a
     * candidate may lie on either side, so the narrower one bounds it there */
    const long double half_ulp = ldexpl(1.0L, mant == 0.5 ? e2 - 55 : e2 - 54) * lnoc_p10(16 - k);
    /* D17 = round(m) (m < 1.1e17 < 2^63: exact conversion); the 15- and 16-digit candidates
     * round m itself (not D17: rounding twice picks the wrong neighbour), through 1/100 and
     * 1/10 in long double, which can miss the nearest by a unit only within 1e-19 of a tie:
     * the test decides, and a miss only means a longer (still exact) text */
    const int64_t d17 = llrintl(m);
    const int64_t d15 = llrintl(m * 0.01L), d16 = llrintl(m * 0.1L);
    const long double tol = 0.98L * half_ulp;
    if (fabsl((long double)d15 * 100.0L - m) < tol) return lnoc_layout(x < 0, (uint64_t)d15, 15, k, buf);
    if (fabsl((long double)d16 * 10.0L - m) < tol) return lnoc_layout(x < 0, (uint64_t)d16, 16, k, buf);
    return lnoc_layout(x < 0, (uint64_t)d17, 17, k, buf);
}

/* The shortest text that reads back as the float32 x (numpy's float32 repr; strtof of it == x),
 * in the same layout.  In double: m = |x| 10^(8-k) with |m - exact| <= 2.3e-16 m (the power
 * of ten and the product), D9 = round(m) is within half a unit (<= 5e-9 relative) plus that of
 * |x|, inside the float's half-ulp (>= 2^-25 = 3e-8 relative); an n-digit candidate (m rounded
 * to n digits, n = 8, 7, ...) is taken while |D - m| < (1 - 1e-6) half-ulp in m's units (the margin,
 * >= 3e-14 relative, dwarfs m's error of 3.3e-16).  A candidate within it implies one with a digit more within it,
 * so the search stops at the first failure. */
static int lnoc_fmt_f32(float xf, char *buf)
{
    const double x = (double)xf;
    const int sp = lnoc_special(x, buf);
    if (sp >= 0) return sp;
    const double ax = fabs(x);
    if (!(ax >= 1.2e-38)) return snprintf(buf, LNOC_FMT_MAX, "%.9g", x);   /* subnormal: exact, not shortest */
    lnoc_fmt_init();
    int e2;
    const double mant = frexp(ax, &e2);
    int k = (int)floor((double)(e2 - 1) * 0.30102999566398120);
    double m = ax * (double)lnoc_p10(8 - k);
    if (m >= 1e9) { ++k; m = ax * (double)lnoc_p10(8 - k); }
    else if (m < 1e8) { --k; m = ax * (double)lnoc_p10(8 - k); }
    const double tol = (1.0 - 1e-6) * ldexp(1.0, mant == 0.5 ? e2 - 26 : e2 - 25) * (double)lnoc_p10(8 - k);
    static const double inv10[9] = {1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8};
    int64_t best = (int64_t)(m + 0.5), q = 1;
    int nd = 9;
    for (int n = 8; n >= 1; --n) {
        /* the nearest n-digit candidate rounds m itself (rounding D9 again can pick the
         * wrong neighbour); the test decides */
        const int64_t qn = q * 10, dn = (int64_t)(m * inv10[9 - n] + 0.5);
        if (!(fabs((double)dn * (double)qn - m) < tol)) break;
        best = dn; q = qn; nd = n;
    }
    return lnoc_layout(x < 0, (uint64_t)best, nd, k, buf);
}

#endif
