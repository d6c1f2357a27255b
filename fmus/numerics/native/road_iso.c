/*
 * ISO 8608 road coefficients in C, bit for bit the ones fmus/models/road.py computes with numpy in
 * Road.__init__ (its `if p.kind == "iso8608":` branch), so a host without Python can build the same road.
 *
 * The chain it mirrors, in draw order:
 *   np.random.PCG64(int(seed))
 *     -> numpy/random/bit_generator.pyx  SeedSequence(seed): _coerce_to_uint32_array, mix_entropy
 *        (hashmix, mix), generate_state(4, np.uint64)
 *     -> numpy/random/src/pcg64/pcg64.c  pcg64_set_seed -> pcg_setseq_128_srandom_r
 *   np.random.Generator(...).uniform(low, high, n)
 *     -> random_uniform: low + (high - low) * next_double, next_double = (next_uint64 >> 11) * 2**-53,
 *        next_uint64 = pcg_setseq_128_xsl_rr_64_random_r (128-bit LCG step, then XSL-RR output)
 *   then road.py's scalar arithmetic, term by term, in the same operation order, with the C library's
 *   sqrt, pow and cos (CPython's math.sqrt, float ** float and math.cos call exactly those).
 *
 * The 128-bit LCG is emulated with two 64-bit halves (no unsigned __int128), so the file is plain C99 and
 * builds with gcc, mingw-w64 gcc and MSVC alike. It is meant for -O2 -std=c99 -ffp-contract=off
 * -fno-fast-math: every double operation must round once, to double, in the order written.
 *
 * Note on numpy's own emulated path (pcg64.h, PCG_EMULATED_128BIT_MATH, used where the compiler has no
 * __uint128_t): its srandom carries bit 47 of initseq.low, `initseq.low & 0x800000000000ULL`, into inc.high
 * where the native path `(initseq << 1) | 1` carries bit 63. This file follows the native path, which is
 * what numpy built with gcc or clang (Linux, macOS, mingw) computes.
 */

#include <float.h>
#include <math.h>
#include <stdint.h>

#ifdef __FAST_MATH__
#error "road_iso.c must not be compiled with -ffast-math: it reproduces numpy's rounding bit for bit"
#endif
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0
#error "road_iso.c needs double arithmetic evaluated in double (FLT_EVAL_METHOD == 0, e.g. SSE2, not x87)"
#endif

#ifndef M_PI
#define M_PI 3.14159265358979323846 /* the double nearest pi: Python's math.pi */
#endif

#ifndef PNC_ROAD_ISO_EXPORT /* fmu.c defines it empty: an FMU exports the FMI functions only */
#ifdef _WIN32
#define PNC_ROAD_ISO_EXPORT __declspec(dllexport)
#else
#define PNC_ROAD_ISO_EXPORT
#endif
#endif

/* ---- numpy/random/bit_generator.pyx: SeedSequence ------------------------------------------------- */

#define SS_POOL_SIZE 4u /* DEFAULT_POOL_SIZE */
#define SS_INIT_A 0x43b0d7e5u
#define SS_MULT_A 0x931e8875u
#define SS_INIT_B 0x8b51f9ddu
#define SS_MULT_B 0x58f38dedu
#define SS_MIX_MULT_L 0xca01f9ddu
#define SS_MIX_MULT_R 0x4973f715u
#define SS_XSHIFT 16u /* np.dtype(np.uint32).itemsize * 8 // 2 */

/* hashmix(value, hash_const): the multiplier is updated in place */
static uint32_t ss_hashmix(uint32_t value, uint32_t *hash_const)
{
    value ^= *hash_const;
    *hash_const *= SS_MULT_A;
    value *= *hash_const;
    value ^= value >> SS_XSHIFT;
    return value;
}

/* mix(x, y) */
static uint32_t ss_mix(uint32_t x, uint32_t y)
{
    uint32_t result = SS_MIX_MULT_L * x - SS_MIX_MULT_R * y;
    result ^= result >> SS_XSHIFT;
    return result;
}

/* SeedSequence(seed).generate_state(4, np.uint64) for a non-negative integer seed below 2**64. */
static void ss_generate_state_u64x4(uint64_t seed, uint64_t out[4])
{
    uint32_t entropy[2]; /* _coerce_to_uint32_array(seed) -> _int_to_uint32_array: 32-bit words, low first */
    unsigned n_entropy = 0;
    uint32_t pool[SS_POOL_SIZE];
    uint32_t hash_const;
    uint32_t words[2 * 4];
    unsigned i, i_src, i_dst;

    if (seed == 0) {
        entropy[n_entropy++] = 0u; /* 0 -> [0], one word */
    }
    while (seed > 0) {
        entropy[n_entropy++] = (uint32_t)(seed & 0xFFFFFFFFu);
        seed >>= 32;
    }
    /* get_assembled_entropy: no spawn key, so the run entropy as it is (never longer than the pool here, so
       mix_entropy's third loop, "add any remaining entropy", never runs) */

    /* mix_entropy(pool, entropy) */
    hash_const = SS_INIT_A;
    for (i = 0; i < SS_POOL_SIZE; ++i) {
        pool[i] = ss_hashmix(i < n_entropy ? entropy[i] : 0u, &hash_const);
    }
    for (i_src = 0; i_src < SS_POOL_SIZE; ++i_src) {
        for (i_dst = 0; i_dst < SS_POOL_SIZE; ++i_dst) {
            if (i_src != i_dst) {
                pool[i_dst] = ss_mix(pool[i_dst], ss_hashmix(pool[i_src], &hash_const));
            }
        }
    }

    /* generate_state(4, np.uint64): 8 uint32 words cycling over the pool ... */
    hash_const = SS_INIT_B;
    for (i = 0; i < 8u; ++i) {
        uint32_t data_val = pool[i % SS_POOL_SIZE];
        data_val ^= hash_const;
        hash_const *= SS_MULT_B;
        data_val *= hash_const;
        data_val ^= data_val >> SS_XSHIFT;
        words[i] = data_val;
    }
    /* ... viewed as little-endian uint64: word 2k is the low half of out[k] */
    for (i = 0; i < 4u; ++i) {
        out[i] = (uint64_t)words[2 * i] | ((uint64_t)words[2 * i + 1] << 32);
    }
}

/* ---- numpy/random/src/pcg64/pcg64.h: 128-bit LCG, emulated with two 64-bit halves ------------------- */

typedef struct {
    uint64_t high;
    uint64_t low;
} u128;

typedef struct {
    u128 state;
    u128 inc;
} pcg64;

#define PCG_DEFAULT_MULTIPLIER_HIGH 2549297995355413924ULL
#define PCG_DEFAULT_MULTIPLIER_LOW 4865540595714422341ULL

/* pcg128_add */
static u128 u128_add(u128 a, u128 b)
{
    u128 r;
    r.low = a.low + b.low;
    r.high = a.high + b.high + (r.low < b.low ? 1u : 0u);
    return r;
}

/* _pcg_mult64: the full 128-bit product of two 64-bit numbers, from 32-bit halves */
static u128 u128_mul64(uint64_t x, uint64_t y)
{
    uint64_t x0 = x & 0xFFFFFFFFu, x1 = x >> 32;
    uint64_t y0 = y & 0xFFFFFFFFu, y1 = y >> 32;
    uint64_t w0 = x0 * y0;
    uint64_t t = x1 * y0 + (w0 >> 32);
    uint64_t w1 = (t & 0xFFFFFFFFu) + x0 * y1;
    u128 r;
    r.low = x * y;
    r.high = x1 * y1 + (t >> 32) + (w1 >> 32);
    return r;
}

/* pcg128_mult: the product modulo 2**128 */
static u128 u128_mul(u128 a, u128 b)
{
    u128 r = u128_mul64(a.low, b.low);
    r.high += a.high * b.low + a.low * b.high;
    return r;
}

/* pcg_setseq_128_step_r: state = state * multiplier + inc */
static void pcg64_step(pcg64 *rng)
{
    u128 mult;
    mult.high = PCG_DEFAULT_MULTIPLIER_HIGH;
    mult.low = PCG_DEFAULT_MULTIPLIER_LOW;
    rng->state = u128_add(u128_mul(rng->state, mult), rng->inc);
}

/* pcg_output_xsl_rr_128_64: rotr64(high ^ low, high >> 58) */
static uint64_t pcg64_output(u128 state)
{
    uint64_t value = state.high ^ state.low;
    unsigned rot = (unsigned)(state.high >> 58);
    return (value >> rot) | (value << ((64u - rot) & 63u));
}

/* pcg64_set_seed(seed = {val[0], val[1]}, inc = {val[2], val[3]}), element 0 the high half, then
   pcg_setseq_128_srandom_r as numpy's native __uint128_t path computes it */
static void pcg64_set_seed(pcg64 *rng, const uint64_t val[4])
{
    u128 initstate, initseq;
    initstate.high = val[0];
    initstate.low = val[1];
    initseq.high = val[2];
    initseq.low = val[3];

    rng->state.high = 0u;
    rng->state.low = 0u;
    /* inc = (initseq << 1) | 1 */
    rng->inc.high = (initseq.high << 1) | (initseq.low >> 63);
    rng->inc.low = (initseq.low << 1) | 1u;
    pcg64_step(rng);
    rng->state = u128_add(rng->state, initstate);
    pcg64_step(rng);
}

/* np.random.PCG64(seed): SeedSequence(seed).generate_state(4, np.uint64), then pcg64_set_seed */
static void pcg64_from_seed(pcg64 *rng, uint64_t seed)
{
    uint64_t val[4];
    ss_generate_state_u64x4(seed, val);
    pcg64_set_seed(rng, val);
}

/* pcg64_next64 = pcg_setseq_128_xsl_rr_64_random_r: step, then output the new state */
static uint64_t pcg64_next64(pcg64 *rng)
{
    pcg64_step(rng);
    return pcg64_output(rng->state);
}

/* _pcg64.pyx pcg64_double -> uint64_to_double: 53 random bits times 2**-53 */
static double pcg64_next_double(pcg64 *rng)
{
    return (double)(pcg64_next64(rng) >> 11) * (1.0 / 9007199254740992.0);
}

/* ---- the road ---------------------------------------------------------------------------------------- */

/* fills packed[0 .. 2 + 4*n) exactly as fmus/models/road.py Road.__init__ builds Road.iso_packed:
   [n, offset, amp[n], amp*omega[n], omega[n], phase[n]]; returns 0, or -1 if n < 1 */
PNC_ROAD_ISO_EXPORT int pnc_road_iso_coefficients(unsigned long long seed, int n, double n_min, double n_max,
                                                  double gd0, double speed, double *packed)
{
    double *amp, *amp_omega, *omega, *phase;
    double dn, low, range, s;
    pcg64 rng;
    int i;

    if (n < 1) {
        return -1;
    }
    amp = packed + 2;
    amp_omega = amp + n;
    omega = amp_omega + n;
    phase = omega + n;

    pcg64_from_seed(&rng, (uint64_t)seed); /* rng = np.random.Generator(np.random.PCG64(int(p.seed))) */
    dn = (n_max - n_min) / (double)n;

    /* jitter = rng.uniform(0.0, 1.0, n); freqs[i] = n_min + (i + jitter[i]) * dn, and at once
       amp = sqrt(2.0 * (gd0 * (f / ISO8608_N0) ** -2.0) * dn) and omega = 2.0 * math.pi * f * p.speed */
    low = 0.0;
    range = 1.0 - low;
    for (i = 0; i < n; ++i) {
        double jitter = low + range * pcg64_next_double(&rng);
        double f = n_min + ((double)i + jitter) * dn;
        amp[i] = sqrt(2.0 * (gd0 * pow(f / 0.1, -2.0)) * dn);
        omega[i] = 2.0 * M_PI * f * speed; /* ((2.0 * pi) * f) * speed */
    }

    /* phase = rng.uniform(0.0, 2.0 * math.pi, n): drawn after all n jitters */
    low = 0.0;
    range = 2.0 * M_PI - low;
    for (i = 0; i < n; ++i) {
        phase[i] = low + range * pcg64_next_double(&rng);
    }

    /* amp_omega = [a * w ...]; offset = _iso_sum(amp, [0.0] * n, phase, 0.0), summed in index order */
    s = 0.0;
    for (i = 0; i < n; ++i) {
        double w = 0.0, t = 0.0;
        amp_omega[i] = amp[i] * omega[i];
        s += amp[i] * cos(w * t + phase[i]);
    }

    packed[0] = (double)n;
    packed[1] = s;
    return 0;
}

/* For tests: SeedSequence(seed).generate_state(4, np.uint64) into out[4]. */
PNC_ROAD_ISO_EXPORT void pnc_road_iso_seed_state(unsigned long long seed, uint64_t *out)
{
    ss_generate_state_u64x4((uint64_t)seed, out);
}

/* For tests: np.random.PCG64(seed).random_raw(count) into out[count]. */
PNC_ROAD_ISO_EXPORT void pnc_road_iso_pcg64_raw(unsigned long long seed, int count, uint64_t *out)
{
    pcg64 rng;
    int i;
    pcg64_from_seed(&rng, (uint64_t)seed);
    for (i = 0; i < count; ++i) {
        out[i] = pcg64_next64(&rng);
    }
}
