/* mjbench fast path: the network controller of thesis Table 2.1 (and the other built-in laws)
 * as a C mjcb_control.
 *
 * This is a line-by-line port of the readable reference implementation
 * (mjbench/sim/dispatcher.py NetworkDispatcher, mjbench/platform/sensors.py,
 * mjbench/control/agent_law.py, mjbench/control/projection.py, mjbench/sim/leader.py,
 * mjbench/adverse/faults.py FaultInjector; the fault tables: mjbench/fast/faults.py;
 * mjbench/safety/cbf.py CbfSafetyFilter and mjbench/safety/model.py CartAcceleration).
 * Each agent runs one law kind (mjbAgent.law; which Python class is which kind:
 * mjbench/fast/laws.py), a port of that law's step():
 *   L_THESIS           mjbench/laws/thesis.py ThesisLaw (Table 2.1, projection)
 *   L_SIGMA_MOD        SigmaModificationLaw (exactly integrated sigma-modification leak)
 *   L_E_MOD            EModificationLaw (exactly integrated e-modification leak)
 *   L_FRICTION_COMP    FrictionCompensationLaw (nominal law + Coulomb compensator, optional
 *                      projection-based adaptation)
 *   L_CONSENSUS        mjbench/laws/consensus.py ConsensusLaw
 *   L_LQR_CENTRALIZED  mjbench/laws/centralized.py CentralizedLQRLaw (global information)
 *   L_DOB              mjbench/laws/dob.py DisturbanceObserverLaw (nominal law + disturbance observer)
 *   L_SUPER_TWISTING   mjbench/laws/super_twisting.py SuperTwistingLaw (nominal law + super-twisting)
 *   L_L1_ADAPTIVE      mjbench/laws/l1_adaptive.py L1AdaptiveLaw (state predictor, projection
 *                      adaptation, low-pass filter)
 *   L_LEARNED          mjbench/laws/learned.py LearnedPolicyLaw (consensus + a residual MLP)
 *   L_EXTERNAL         a vectorized Python law (mjbench/laws/api.py), called from Python for many
 *                      runs at once between the two phases of each tick, mjb_lockstep_sense and
 *                      mjb_lockstep_finish (mjbench/batch/lockstep.py); it only ever runs there
 * The faults act on the readings, the messages and the voltages, whatever the law; the safety
 * filter (mjbNet.filter) on the laws' voltages, before the actuator faults.
 * Every floating-point operation is done in the order the reference does it (its products
 * in mjbench/control/ordered.py's one order, its sums as numpy's pairwise sum), so that the
 * trajectory matches the reference bit for bit on every CPU. Compiled with
 * -ffp-contract=off: no multiply-add is fused.
 *
 * Where the controller's state lives. One network's state is a flat array of doubles
 * (layout: mjbNet.off_*, mjbench/fast/layout.py), either
 *   - data->userdata (mujoco.batch, and single runs on a model with room for it): then
 *     MuJoCo's own state save/restore (mj_getState / mj_setState with mjSTATE_USERDATA,
 *     and the rows of mujoco.batch) carry the controller with the plant. userdata[0]
 *     holds MJB_MAGIC (a reset plant, whose userdata is zero, is left alone) and, in a
 *     batch, userdata[1] the index of the simulation's instance in the batch registry;
 *   - or an array owned by the Python dispatcher (single runs on the builder's plant).
 * An instance is a network's read-only parameters (gains, matrices, indices) plus an
 * optional log buffer. A single run's dispatcher owns one of MJB_NSLOTS slots, and its
 * callback is that slot's function mjb_control_<k>; mujoco.batch uses mjb_control_batch.
 *
 * Thread safety: while stepping, the callback only reads the parameters and writes the
 * state it is given and its own instance's log rows, so mujoco.batch may call it from
 * many threads at once.
 */

#include <math.h>
#include <stddef.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define MJB_MAGIC 7.0190505e6  /* userdata[0] marks a state written by mjbench */
#define MJB_ABI 18             /* bump when a struct below changes; the one home of the number
                                  (mjbench/fast/build.py reads it from here) */
#define MJB_MAXQ 8             /* largest n + 1 (state + integrator) per agent */
#define MJB_PI 3.141592653589793 /* Python math.pi */

/* ---------------------------------------------------------------- parameters */

/* The law kinds (mjbench/fast/laws.py LAW_KINDS). */
enum {
  L_THESIS = 0, L_SIGMA_MOD = 1, L_E_MOD = 2, L_FRICTION_COMP = 3, L_CONSENSUS = 4, L_LQR_CENTRALIZED = 5,
  L_DOB = 6, L_SUPER_TWISTING = 7, L_L1_ADAPTIVE = 8, L_LEARNED = 9, L_EXTERNAL = 10
};

/* One agent. Its state (offsets into the state vector): xr[n] zr z W[s] meas[n] aux[...], where
 * aux is [u_fc] (friction_comp), [out, r] (consensus), [out, z_all[N]] (lqr_centralized),
 * [d_hat, u_dob, prediction, has_prediction] (dob), [v, u_st, s] (super_twisting),
 * [out, r, u_res] (learned), [out] (external),
 * [xi_hat[q], eta, u_ad, error_norm, active] (l1_adaptive, whose theta_hat is in W), with
 * out the message it broadcast at the latest tick; consensus keeps its z in the z slot; the
 * thesis slots a law does not use stay zero. */
typedef struct {
  int law;            /* L_* */
  int n;              /* plant states (4 pendulum cart, 2 bare cart) */
  int q;              /* n + 1: xi = [x; z] */
  int s;              /* basis size, sigma = [1, x] -> n + 1 */
  int chan0;          /* first sensor channel of this agent */
  int nchan;          /* its channels: positions chan0.., velocities of the same channels */
  int actuator;       /* ctrl index */
  int nin;            /* in-neighbours */
  const int* in_idx;  /* (nin) agent indices, graph order */
  const double* in_w; /* (nin) a_ij */
  int k_leader;       /* k_i in {0, 1} */
  const double* K1;   /* (n) */
  double K2;
  const double* C;    /* (n) */
  const double* Phi;  /* (q x q) row-major, xi_r+ = Phi xi_r + Gam mu */
  const double* Gam;  /* (q) */
  const double* P;    /* (q x q) row-major */
  const double* Bbar; /* (q) */
  const double* Gamma;/* (s x s) row-major */
  double eps, w_max, substep_fraction;
  int max_substeps;
  int off_xr, off_zr, off_z, off_w; /* state offsets */
  int off_meas;       /* offset of this agent's latest measurement (n) */
  const int* in_link; /* (nin) faulty-link slot of in-neighbour j -> this agent, or -1 */
  int leader_link;    /* faulty-link slot of leader -> this agent, or -1 */
  /* the law's own adaptation schedule (ThesisLaw.adaptation_on): 0 never (also a law without
   * adaptive weights, or friction_comp with adaptive false), 1 on, 2 from switch_time on */
  int adapt_mode;
  double switch_time;
  int has_weights;    /* the Python law has W_hat (else its weight norm is NaN) */
  double leak;        /* sigma_mod: sigma_s; e_mod: sigma_e (1/s per unit of Gamma) */
  double fc_gain;     /* friction_comp: F_c_hat / b_u (N * V/N = V), as coulomb_n * volts_per_newton */
  double fc_speed;    /* friction_comp: v_s (m/s) */
  int vel_index;      /* friction_comp, dob: index of xdot in the measurement */
  double feedforward; /* consensus: K1 C^T (V/m) */
  int nrow;           /* lqr_centralized: n_total + N */
  const double* row;  /* lqr_centralized: (nrow) this agent's row of the stacked gain K */
  const double* C_all;/* lqr_centralized: (n_total) every agent's C, concatenated in agent order */
  int off_aux;        /* the law's extra states (above) */
  /* learned (ResidualPolicy, mjbench/laws/learned.py): K1, K2, C, feedforward as consensus, and */
  int nhid;           /* H hidden units */
  int nfeat;          /* m features */
  const int* feat_src;      /* (m) -1: e = y - r, -2: z, i >= 0: the reading x[i] */
  const double* feat_scale; /* (m) s_k: f_k = v_k * s_k */
  const double* W1;   /* (H x m) row-major */
  const double* b1;   /* (H) */
  const double* w2;   /* (H) */
  double b2;
  double res_gain;    /* g = residual_scale * u_max (V) */
  /* dob (DisturbanceObserverLaw): d_hat+ = alpha d_hat + beta (xdot - p) / bd_v,
   * u_dob = clip(-(gain d_hat), max), p = ad_v . x + bd_v clip(u, u_limit) */
  const double* dob_ad; /* (n) ad_v, the xdot row of the exact ZOH Ad */
  double dob_bd;        /* bd_v (m/s per V) */
  double dob_alpha, dob_beta, dob_gain, dob_max, u_limit;
  /* super_twisting (SuperTwistingLaw): s = (xi~ P) . Bbar / st_b,
   * u_st = -(k1 sqrt|s| sign s) + v [- st_r . xi~], v+ = v - T (k2 sign s) */
  double st_k1, st_k2, st_b;
  const double* st_r; /* (q) r = Bbar^T P A_f / b, the equivalent control's row */
  int st_equivalent;  /* 1: u_st includes -r . xi~ */
  /* l1_adaptive: the predictor xi_hat+ = Phi_p xi_hat + Gam_p mu + Gb (u_ad + theta^T sigma) and the
   * filter eta+ = lp_a eta + lp_b r (L1AdaptiveLaw.Phi_p, Gam_p, G_b, filter_a, filter_b) */
  const double* Phi_p;/* (q x q) row-major */
  const double* Gam_p;/* (q) */
  const double* Gb;   /* (q) */
  double lp_a, lp_b;
} mjbAgent;

/* A fault (mjbench/adverse/faults.py FaultInjector, one entry of the scenario's faults).
 * The kinds: F_<name> = id of the table mjbench/adverse/kinds.py (tests/test_fault_kinds.py
 * compares them); a new one also needs its case in fault_kind_known() below, or
 * mjb_check_faults() refuses it. Sensor kinds are 0-9, actuator kinds 10-19. */
enum {
  F_SENSOR_BIAS = 0, F_SENSOR_DRIFT = 1, F_SENSOR_NOISE = 2, F_SENSOR_STUCK = 3, F_SENSOR_DROPOUT = 4,
  F_ACTUATOR_BIAS = 10, F_ACTUATOR_GAIN = 11, F_ACTUATOR_SATURATION = 12, F_ACTUATOR_DEADZONE = 13,
  F_FALSE_REFERENCE = 20,
  F_LINK_DELAY = 30, F_LINK_CUT = 31, F_LINK_LOSS = 32
};

typedef struct {
  int kind;
  int target;          /* sensor: channel; actuator, false_reference: agent; link: link slot */
  double start, end;   /* active: t >= start - 1e-12 and t < end - 1e-12 (end = inf: no end) */
  double a;            /* bias value, drift rate, probability, volts, gain, limit, width, value_m or offset_m */
  int has_value;       /* false_reference: value_m given (else offset_m) */
  int delay_steps;     /* link_delay: whole control periods */
  const double* draws; /* sensor_noise: N(0, std^2); sensor_dropout, link_loss: U[0, 1); one per active tick */
  long long ndraws;
  int off;             /* state: [draws used, held, has held, last, has last] */
} mjbFault;

/* A directed link with faults: its last delivered message and, with a delay, its history. */
typedef struct {
  int sender;          /* agent index, -1 for the leader */
  int hist_len;        /* 0, or the longest delay + 1 */
  int off;             /* state: [last delivered, next write position, history (hist_len)] */
  int nfault;
  const int* faults;   /* (nfault) indices into mjbNet.faults, scenario order */
} mjbLink;

/* The CBF safety filter (mjbench/safety/cbf.py CbfSafetyFilter; built from a reference
 * CbfSafetyFilter's own numbers by mjbench/fast/layout.py filter_struct). Its state, from off:
 *   [ticks, written]  gaps[npair] rates[npair]  per agent [MJB_FA]  ring[capacity x MJB_FREC]
 * gaps / rates: the range sensors' latest readings and filtered rates (the DerivativeFilter's
 * previous input and output); per agent (FA_*): the counters of CbfSafetyFilter and its open
 * episode; ring: one record per episode start [t, agent, constraint, change, last active time
 * of the agent's previous episode or NaN], record j at (j mod capacity), written = records so
 * far (the Python side drains them: mjbench/fast/dispatcher.py KernelSafetyFilter). */
#define MJB_FA 13
#define MJB_FREC 5
enum { FA_ACTIVE_TICKS = 0, FA_INFEASIBLE = 1, FA_INTEGRAL = 2, FA_MAX_CHANGE = 3, FA_MIN_END = 4, FA_MIN_SPACING = 5,
       FA_OPEN = 6, FA_START = 7, FA_LAST = 8, FA_WHICH = 9, FA_ACTIVE = 10, FA_PREV_X = 11, FA_VEL = 12 };

typedef struct {
  int npair;
  const int* pair_left;     /* (npair) agent index of each adjacent pair's left cart (track order) */
  const int* pair_right;    /* (npair) */
  const int* right_pair;    /* (nagent) the pair this agent is the left one of, or -1 */
  const int* left_pair;     /* (nagent) the pair this agent is the right one of, or -1 */
  const double* start;      /* (nagent) start position (m) */
  const double* half_len;   /* (nagent) half the body's length (m) */
  const double* upper_x;    /* (nagent) L/2 - margin - l/2 (m) */
  const double* model;      /* (nagent x 9) CartAcceleration: has_pendulum J_eq B_e b_u m l J_p B_p g */
  const double* rate_a;     /* (npair) the range rate's DerivativeFilter: v = a v1 + b (p - p1) */
  const double* rate_b;     /* (npair) */
  const double* vel_a;      /* (nagent) the filter's own velocity DerivativeFilter: v = a v1 + b (x - x1) */
  const double* vel_b;      /* (nagent) */
  double half_track, alpha, brake, spacing_m, resolution, episode_gap;
  int spacing;              /* a spacing constraint (spacing_m given) */
  int capacity;             /* records in the ring */
  int off;                  /* state offset (above) */
  int off_ring;             /* state offset of the ring */
} mjbFilter;

typedef struct {
  int abi;
  int nagent;
  const mjbAgent* agents;
  /* model sizes the parameters were built for (a different model is left alone) */
  int nq, nv, nu;
  /* sensors */
  int nchan;
  const int* qpos_adr;      /* (nchan) */
  const int* dof_adr;       /* (nchan) */
  const double* resolution; /* (nchan) */
  int ideal;
  /* velocity filter, coefficients per channel (each channel has its own cutoff) */
  const double* filt_a;             /* (nchan) first order: v = a v1 + b (p - p1) */
  const double* filt_b;             /* (nchan) */
  int filt_order;                   /* 1 or 2 */
  const double* filt_b0;            /* (nchan) second order: v = b0 (p - p2) - a1 v1 - a2 v2 */
  const double* filt_a1;            /* (nchan) */
  const double* filt_a2;            /* (nchan) */
  /* timing, limits */
  double period;
  double voltage_limit;
  /* leader y0' = (-y0 + c) / tau, exact per period: y0+ = decay y0 + (1 - decay) c */
  double leader_decay;
  int cmd_kind;             /* 0 square, 1 step, 2 sine, 3 ramp, 4 constant */
  double cmd_amp, cmd_half, cmd_start, cmd_slope;
  /* true-state indices for the log */
  const int* slide_qpos;    /* (nagent) */
  const int* hinge_qpos;    /* (nagent), -1 for a bare cart */
  /* state layout */
  int state_size;
  int off_tick, off_y0, off_prev, off_vel, off_prev2, off_vel2;
  int off_rec_time, off_rec_y0, off_rec_cmd, off_rec_adapt, off_rec_msg, off_rec_volt, off_rec_ucmd, off_rec_ref, off_rec_ufilt;
  /* faults (nfault = 0: none) */
  int nfault;
  const mjbFault* faults;
  int nlink;
  const mjbLink* links;
  /* the safety filter, or NULL (safety.filter.kind: none) */
  const mjbFilter* filter;
} mjbNet;

typedef struct {
  const mjbNet* net;
  double* log;        /* log_rows x log_cols (>= 4 + 5 nagent), or NULL */
  long long log_rows;
  long long log_every;
  long long log_cols;
  /* a full row (the run log's record, mjbench/fast/dispatcher.py attach_log(full=True)): after
   * the 4 + 5 nagent columns, state[span_start .. span_start + span_len) (the agents' states and
   * the latest tick's record), then time qpos[nq] qvel[nv] act[na] qacc_warmstart[nv] ctrl[nu]
   * (mj_setState's vector for TIME|QPOS|QVEL|ACT|WARMSTART|CTRL);
   * span_len <= 0 (a zeroed struct): not a full row */
  long long span_start;
  long long span_len;
} mjbInstance;

/* ---------------------------------------------------------------- registry */

typedef int (*mjbHook)(void);   /* 0: go on; 1: raised (message set); 2: interrupted (Ctrl-C) */
typedef void (*mjbInterrupt)(void);

/* A single run's dispatcher holds one of MJB_NSLOTS slots; slot k's callback is the function
 * mjb_control_k, so several dispatchers can exist at once, each with its own state. */
#define MJB_NSLOTS 16

typedef struct {
  const mjbInstance* inst;
  double* state;            /* NULL: the state is in data->userdata */
  mjbHook hook;
  long long hook_every;
  mjbInterrupt interrupt;   /* PyErr_SetInterrupt: re-raise Ctrl-C after mj_step returns */
  char error[512];
} mjbSlot;

static mjbSlot g_slot[MJB_NSLOTS];

/* mujoco.batch: one registry of instances; each simulation's userdata[1] names its instance. */
static const mjbInstance* g_batch = NULL;
static int g_nbatch = 0;

int mjb_abi(void) { return MJB_ABI; }
double mjb_magic(void) { return MJB_MAGIC; }
int mjb_maxq(void) { return MJB_MAXQ; }
int mjb_nslots(void) { return MJB_NSLOTS; }

/* sizeof the parameter structs, compared with their ctypes mirrors (mjbench/fast/build.py) */
long long mjb_struct_size(int which) {
  switch (which) {
    case 0: return (long long)sizeof(mjbAgent);
    case 1: return (long long)sizeof(mjbFault);
    case 2: return (long long)sizeof(mjbLink);
    case 3: return (long long)sizeof(mjbNet);
    case 4: return (long long)sizeof(mjbInstance);
    case 5: return (long long)sizeof(mjbFilter);
  }
  return -1;
}

void mjb_slot_set(int k, const mjbInstance* inst, double* state) {
  if (k < 0 || k >= MJB_NSLOTS) return;
  g_slot[k].inst = inst;
  g_slot[k].state = state;
}

void mjb_slot_set_hook(int k, mjbHook hook, long long every, mjbInterrupt interrupt) {
  if (k < 0 || k >= MJB_NSLOTS) return;
  g_slot[k].hook = hook;
  g_slot[k].hook_every = every > 0 ? every : 1;
  g_slot[k].interrupt = interrupt;
}

void mjb_slot_set_error(int k, const char* message) {
  if (k < 0 || k >= MJB_NSLOTS) return;
  strncpy(g_slot[k].error, message, sizeof(g_slot[k].error) - 1);
  g_slot[k].error[sizeof(g_slot[k].error) - 1] = 0;
}

void mjb_slot_clear(int k) {
  if (k < 0 || k >= MJB_NSLOTS) return;
  memset(&g_slot[k], 0, sizeof(mjbSlot));
}

void mjb_set_batch(const mjbInstance* inst, int n) {
  g_batch = inst;
  g_nbatch = n;
}

/* ------------------------------------------------------- the products' one order */
/* Every per-tick product of the reference laws is computed in mjbench/control/ordered.py in
 * plain IEEE double arithmetic, left to right, with no fused multiply-add:
 * s = 0; s = s + a_i * b_i. The same here (compiled with -ffp-contract=off, so nothing is
 * fused behind our back), so the two controllers agree bit for bit on every CPU. (numpy's
 * own `@` goes to OpenBLAS, whose order depends on the micro-kernel it picks per CPU.) */

static double dot(const double* a, const double* b, int n) {
  double s = 0.0;
  for (int i = 0; i < n; i++) s = s + a[i] * b[i];
  return s;
}

/* y = A x, A (n x n) row-major with leading dimension lda: y_i = dot(A_i., x). */
static void matvec(const double* A, int lda, const double* x, int n, double* y) {
  for (int i = 0; i < n; i++) y[i] = dot(A + (size_t)i * lda, x, n);
}

/* y = x A, A (n x n) row-major: y_j = sum_i x_i A_ij, i left to right. */
static void vecmat(const double* x, const double* A, int n, double* y) {
  for (int j = 0; j < n; j++) {
    double r = 0.0;
    for (int i = 0; i < n; i++) r = r + x[i] * A[(size_t)i * n + j];
    y[j] = r;
  }
}

/* numpy's sum of a contiguous 1-D array (pairwise summation, blocks of 8). */
static double pairwise_sum(const double* a, int n) {
  if (n < 8) {
    double r = -0.0;
    for (int i = 0; i < n; i++) r = r + a[i];
    return r;
  }
  if (n <= 128) {
    double r[8];
    int i;
    for (int j = 0; j < 8; j++) r[j] = a[j];
    for (i = 8; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; j++) r[j] = r[j] + a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; i++) res = res + a[i];
    return res;
  }
  int n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

static double numpy_sum(const double* a, int n) { return 0.0 + pairwise_sum(a, n); }

/* np.linalg.norm(column, axis=0) for a column of s < 8 entries: sqrt of the sequential sum. */
static double column_norm(const double* w, int s) {
  double acc = w[0] * w[0];
  for (int i = 1; i < s; i++) acc = acc + w[i] * w[i];
  return sqrt(acc);
}

/* ---------------------------------------------------------------- the law */

/* Proj(theta, y) of eq. 2.1 (mjbench/control/projection.py proj). */
static void proj(const double* theta, const double* y, const double* Gamma, int s, double theta_max,
                 double eps, double* out) {
  double tm2 = theta_max * theta_max;
  double f = ((1.0 + eps) * dot(theta, theta, s) - tm2) / (eps * tm2);
  if (f <= 0.0) {
    memcpy(out, y, sizeof(double) * s);
    return;
  }
  double c = 2.0 * (1.0 + eps);
  double den = eps * tm2;
  double g[MJB_MAXQ], Gg[MJB_MAXQ];
  for (int i = 0; i < s; i++) g[i] = (c * theta[i]) / den;
  double gy = dot(g, y, s);
  if (gy <= 0.0) {
    memcpy(out, y, sizeof(double) * s);
    return;
  }
  matvec(Gamma, s, g, s, Gg);
  double k = f * gy / dot(g, Gg, s);
  for (int i = 0; i < s; i++) out[i] = y[i] - k * Gg[i];
}

/* DistributedAdaptiveAgent._advance_weights: sub-stepped Euler of W' = Proj_m(W, Y), then the guard. */
static void advance_weights(const mjbAgent* a, double* W, const double* Y, double dt) {
  int s = a->s;
  double step_size = dt * column_norm(Y, s);
  double sub = ceil(step_size / (a->substep_fraction * a->eps * a->w_max));
  long long n_sub;
  if (!(sub >= 1.0)) n_sub = 1;  /* also NaN: the reference would raise; keep going with 1 */
  else if (sub > (double)a->max_substeps) n_sub = a->max_substeps;
  else n_sub = (long long)sub;
  double h = dt / (double)n_sub;
  double rate[MJB_MAXQ];
  for (long long k = 0; k < n_sub; k++) {
    proj(W, Y, a->Gamma, s, a->w_max, a->eps, rate);
    for (int i = 0; i < s; i++) W[i] = W[i] + h * rate[i];
  }
  double norm = column_norm(W, s);
  if (norm > a->w_max) {
    double factor = a->w_max / norm;
    for (int i = 0; i < s; i++) W[i] = W[i] * factor;
  }
}

static double command_value(const mjbNet* net, double t) {
  if (net->cmd_kind == 4) return net->cmd_amp;
  if (t < net->cmd_start) return 0.0;
  double elapsed = t - net->cmd_start;
  switch (net->cmd_kind) {
    case 0: {
      double half_periods = floor(elapsed / net->cmd_half + 1e-12);
      return fmod(half_periods, 2.0) == 0.0 ? net->cmd_amp : -net->cmd_amp;
    }
    case 1:
      return net->cmd_amp;
    case 2:
      return net->cmd_amp * sin(MJB_PI * elapsed / net->cmd_half);
    case 3: {
      double limit = fabs(net->cmd_amp);
      double v = net->cmd_slope * elapsed;
      v = (v < limit) ? v : limit;   /* Python min(limit, v) */
      v = (v > -limit) ? v : -limit; /* Python max(-limit, v) */
      return v;
    }
  }
  return 0.0;
}

/* ThesisLaw.adaptation_on: the law is adaptive and its AdaptationSchedule.is_on(t). */
static int adaptation_on(const mjbAgent* a, double t) {
  if (a->adapt_mode == 0) return 0;
  if (a->adapt_mode == 1) return 1;
  return t >= a->switch_time - 1e-12;
}

/* ---------------------------------------------------------------- faults */

/* 1 if this kernel implements the fault kind (each case below has its code in the switches). */
static int fault_kind_known(int kind) {
  switch (kind) {
    case F_SENSOR_BIAS: case F_SENSOR_DRIFT: case F_SENSOR_NOISE: case F_SENSOR_STUCK: case F_SENSOR_DROPOUT:
    case F_ACTUATOR_BIAS: case F_ACTUATOR_GAIN: case F_ACTUATOR_SATURATION: case F_ACTUATOR_DEADZONE:
    case F_FALSE_REFERENCE:
    case F_LINK_DELAY: case F_LINK_CUT: case F_LINK_LOSS:
      return 1;
  }
  return 0;
}

int mjb_fault_kind_known(int kind) { return fault_kind_known(kind); }

/* The table's targets (mjbench/adverse/kinds.py FaultKind.target), by id, not by id ranges. */
static int is_sensor_fault(int kind) {
  switch (kind) {
    case F_SENSOR_BIAS: case F_SENSOR_DRIFT: case F_SENSOR_NOISE: case F_SENSOR_STUCK: case F_SENSOR_DROPOUT:
      return 1;
  }
  return 0;
}

static int is_actuator_fault(int kind) {
  switch (kind) {
    case F_ACTUATOR_BIAS: case F_ACTUATOR_GAIN: case F_ACTUATOR_SATURATION: case F_ACTUATOR_DEADZONE:
      return 1;
  }
  return 0;
}

/* The index of the first of n faults whose kind this kernel does not implement, or -1: the
 * Python side (mjbench/fast/faults.py check_fault_kinds) refuses such a network, rather than
 * run a fault that would do nothing. */
int mjb_check_faults(const mjbFault* faults, int n) {
  for (int k = 0; k < n; k++)
    if (!fault_kind_known(faults[k].kind)) return k;
  return -1;
}

static int fault_active(const mjbFault* f, double t) {
  return t >= f->start - 1e-12 && t < f->end - 1e-12;
}

/* the fault's next pre-drawn number (0 for noise, 1 for a probability, past the end) */
static double next_draw(const mjbFault* f, double* st, double past_end) {
  double* used = st + f->off;
  long long k = (long long)(*used);
  *used = *used + 1.0;
  return k < f->ndraws ? f->draws[k] : past_end;
}

/* FaultInjector.corrupt_readings: the sensor faults, in scenario order, on the readings. */
static void corrupt_readings(const mjbNet* net, double* st, double t, double* r) {
  for (int k = 0; k < net->nfault; k++) {
    const mjbFault* f = net->faults + k;
    if (!is_sensor_fault(f->kind)) continue;
    int i = f->target;
    double* fs = st + f->off; /* [used, held, has_held, last, has_last] */
    if (!fault_active(f, t)) {
      fs[2] = 0.0;
      fs[3] = r[i];
      fs[4] = 1.0;
      continue;
    }
    switch (f->kind) {
      case F_SENSOR_BIAS: r[i] = r[i] + f->a; break;
      case F_SENSOR_DRIFT: r[i] = r[i] + f->a * (t - f->start); break;
      case F_SENSOR_NOISE: r[i] = r[i] + next_draw(f, st, 0.0); break;
      case F_SENSOR_STUCK:
        if (fs[2] == 0.0) {
          fs[1] = fs[4] != 0.0 ? fs[3] : r[i];
          fs[2] = 1.0;
        }
        r[i] = fs[1];
        break;
      case F_SENSOR_DROPOUT:
        if (next_draw(f, st, 1.0) < f->a && fs[4] != 0.0) r[i] = fs[3];
        break;
    }
    fs[3] = r[i];
    fs[4] = 1.0;
  }
}

/* FaultInjector.actuate: the actuator faults, in scenario order (before the DAC clip). */
static void actuate(const mjbNet* net, double t, double* u) {
  for (int k = 0; k < net->nfault; k++) {
    const mjbFault* f = net->faults + k;
    if (!is_actuator_fault(f->kind) || !fault_active(f, t)) continue;
    double v = u[f->target];
    switch (f->kind) {
      case F_ACTUATOR_BIAS: v = v + f->a; break;
      case F_ACTUATOR_GAIN: v = v * f->a; break;
      case F_ACTUATOR_SATURATION:
        v = (-f->a > v) ? -f->a : v; /* Python max(v, -limit) */
        v = (f->a < v) ? f->a : v;   /* Python min(., limit) */
        break;
      case F_ACTUATOR_DEADZONE: {
        double sign = (v > 0.0) ? 1.0 : ((v < 0.0) ? -1.0 : (v == 0.0 ? 0.0 : v)); /* np.sign */
        v = fabs(v) <= f->a ? 0.0 : v - sign * f->a;
        break;
      }
    }
    u[f->target] = v;
  }
}

/* FaultInjector.sent_messages: false references, then every delayed link's history grows. */
static void send_messages(const mjbNet* net, double* st, double t, const double* msg, double y0, double* sent) {
  for (int k = 0; k < net->nagent; k++) sent[k] = msg[k];
  for (int k = 0; k < net->nfault; k++) {
    const mjbFault* f = net->faults + k;
    if (f->kind != F_FALSE_REFERENCE || !fault_active(f, t)) continue;
    sent[f->target] = f->has_value ? f->a : sent[f->target] + f->a;
  }
  for (int l = 0; l < net->nlink; l++) {
    const mjbLink* link = net->links + l;
    if (!link->hist_len) continue;
    double* ls = st + link->off;
    int pos = (int)ls[1];
    ls[2 + pos] = link->sender < 0 ? y0 : sent[link->sender];
    ls[1] = (double)((pos + 1) % link->hist_len);
  }
}

/* FaultInjector.deliver: the message a receiver gets on a link with faults. */
static double deliver(const mjbNet* net, double* st, double t, int slot, double value) {
  const mjbLink* link = net->links + slot;
  double* ls = st + link->off;
  for (int j = 0; j < link->nfault; j++) {
    const mjbFault* f = net->faults + link->faults[j];
    if (!fault_active(f, t)) continue;
    if (f->kind == F_LINK_DELAY) {
      int newest = ((int)ls[1] - 1 + link->hist_len) % link->hist_len;
      value = ls[2 + (newest - f->delay_steps + link->hist_len) % link->hist_len];
    } else if (f->kind == F_LINK_CUT) {
      value = ls[0];
    } else if (f->kind == F_LINK_LOSS) {
      if (next_draw(f, st, 1.0) < f->a) value = ls[0];
    }
  }
  ls[0] = value;
  return value;
}

/* ---------------------------------------------------------------- the laws' steps */

/* _LeakyAgent._advance_weights (mjbench/laws/thesis.py): each weight's leak ODE
 * w_j' = Y_j - a_j w_j, Y held, integrated exactly over dt:
 *   w_j+ = exp(-a_j dt) w_j + (-expm1(-a_j dt) / a_j) Y_j   (w_j + dt Y_j for a_j <= 0 or NaN),
 * a_j = sigma_s Gamma_jj (sigma_mod) or sigma_e |xi~^T P Bbar| Gamma_jj (e_mod) (_LeakyAgent.leak_rates).
 * exp and expm1 are libm's, as Python's math.exp and math.expm1. */
static void leak_weights(const mjbAgent* a, double* W, const double* Y, double e_PB, double dt) {
  int s = a->s;
  double scale = a->law == L_SIGMA_MOD ? a->leak : a->leak * fabs(e_PB);
  for (int j = 0; j < s; j++) {
    double rate = scale * a->Gamma[(size_t)j * s + j];
    if (rate > 0.0) W[j] = exp(-rate * dt) * W[j] + (-expm1(-rate * dt) / rate) * Y[j];
    else W[j] = W[j] + dt * Y[j];
  }
}

/* DisturbanceObserverLaw.observe and .extra_voltage (mjbench/laws/dob.py, eq. 5-6 and 1), on its
 * aux [d_hat, u_dob, p, has_p]: with a prediction p of the previous period,
 *   d_hat = alpha d_hat + beta ((xdot - p) / bd_v);   u_dob = clip(-(gain d_hat), max). Returns u_dob. */
static double clip_symmetric(double v, double limit) {
  v = v < -limit ? -limit : v; /* dob.py clip: the same two comparisons (NaN passes) */
  return v > limit ? limit : v;
}

static double dob_compensation(const mjbAgent* a, double* aux, const double* x) {
  if (aux[3] != 0.0) {
    double raw = (x[a->vel_index] - aux[2]) / a->dob_bd;
    aux[0] = a->dob_alpha * aux[0] + a->dob_beta * raw;
  }
  aux[1] = clip_symmetric(-(a->dob_gain * aux[0]), a->dob_max);
  return aux[1];
}

/* DisturbanceObserverLaw.step: the nominal model's prediction of the next velocity reading,
 * p = ad_v . x + bd_v clip(u, u_limit) (eq. 5), from the commanded u clipped as the DAC does. */
static void dob_predict(const mjbAgent* a, double* aux, const double* x, double u) {
  aux[2] = dot(a->dob_ad, x, a->n) + a->dob_bd * clip_symmetric(u, a->u_limit);
  aux[3] = 1.0;
}

/* SuperTwistingLaw.extra_voltage (mjbench/laws/super_twisting.py, eq. 2-3), on its aux [v, u_st, s]:
 *   xi~ = [x - x_r; z - z_r],  s = dot(vecmat(xi~, P), Bbar) / b,
 *   u_st = -(k1 sqrt|s| sign(s)) + v  (- dot(r, xi~) with the equivalent control),
 *   v+ = v - T (k2 sign(s)), sign(0) = 0. Returns u_st. sqrt is libm's, as Python's math.sqrt. */
static double sign_of(double v) { return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0); }

static double super_twisting(const mjbAgent* a, double* aux, const double* x, const double* xr, double zr, double z,
                             double dt) {
  int n = a->n, q = a->q;
  double xi[MJB_MAXQ], v[MJB_MAXQ];
  for (int i = 0; i < n; i++) xi[i] = x[i] - xr[i];
  xi[n] = z - zr;
  vecmat(xi, a->P, q, v);
  double s = dot(v, a->Bbar, q) / a->st_b;
  double sg = sign_of(s);
  double u = -(a->st_k1 * sqrt(fabs(s)) * sg) + aux[0];
  if (a->st_equivalent) u = u - dot(a->st_r, xi, q);
  aux[2] = s;
  aux[1] = u;
  aux[0] = aux[0] - dt * (a->st_k2 * sg);
  return u;
}

/* ThesisLaw.step and its subclasses SigmaModificationLaw, EModificationLaw,
 * FrictionCompensationLaw (mjbench/laws/thesis.py):
 *   u = DistributedAdaptiveAgent.control (eq. 2.17: -K1 x - K2 z - W^T sigma(x) when on)
 *       + extra_voltage (friction_comp: compensation_voltage = F_c_hat / b_u tanh(xdot / v_s);
 *         dob: dob_compensation, then dob_predict from the total u; super_twisting:
 *         super_twisting; else 0.0),
 * then DistributedAdaptiveAgent.advance: x_r, z_r (eq. 2.6-2.7, the exact step Phi, Gam), z
 * (eq. 2.19) and, when on, W (eq. 2.20 projection: advance_weights; the leaks: leak_weights).
 * recv: the in-neighbours' messages y_rj as delivered, y0k the leader's (if k_i = 1).
 * Returns u (V); the reference (C x_r at the start of the period) is the tick's message. */
static double thesis_step(const mjbAgent* a, double* st, const double* x, const double* recv, double y0k, int on,
                          double dt) {
  int n = a->n, q = a->q, s = a->s;
  double* xr = st + a->off_xr;
  double* zr = st + a->off_zr;
  double* z = st + a->off_z;
  double* W = st + a->off_w;
  double sigma[MJB_MAXQ];
  sigma[0] = 1.0;
  for (int i = 0; i < n; i++) sigma[i + 1] = x[i];

  double u = -dot(a->K1, x, n) - a->K2 * (*z);
  if (on) u = u - dot(W, sigma, s);
  double extra = 0.0;
  if (a->law == L_FRICTION_COMP) {
    extra = a->fc_gain * tanh(x[a->vel_index] / a->fc_speed);
    st[a->off_aux] = extra; /* FrictionCompensationLaw._u_fc */
  } else if (a->law == L_DOB) {
    extra = dob_compensation(a, st + a->off_aux, x);
  } else if (a->law == L_SUPER_TWISTING) {
    extra = super_twisting(a, st + a->off_aux, x, xr, *zr, *z, dt);
  }
  u = u + extra;
  if (a->law == L_DOB) dob_predict(a, st + a->off_aux, x, u);

  /* mu = (sum_j a_ij y_rj + k_i y0) / (d_i + k_i) (DistributedAdaptiveAgent.mu) */
  double total = numpy_sum(a->in_w, a->nin) + (double)a->k_leader;
  double acc = 0.0;
  for (int j = 0; j < a->nin; j++) acc = acc + a->in_w[j] * recv[j]; /* dot(a, y_r) */
  if (a->k_leader) acc = acc + y0k;
  double mu = acc / total;

  double Y[MJB_MAXQ], e_PB = 0.0;
  if (on) {
    double xi[MJB_MAXQ], v[MJB_MAXQ], Gs[MJB_MAXQ];
    for (int i = 0; i < n; i++) xi[i] = x[i] - xr[i];
    xi[n] = *z - *zr;
    vecmat(xi, a->P, q, v);
    e_PB = dot(v, a->Bbar, q);
    matvec(a->Gamma, s, sigma, s, Gs);
    for (int i = 0; i < s; i++) Y[i] = Gs[i] * e_PB;
  }
  double y = dot(a->C, x, n);
  double xi_r[MJB_MAXQ], nxt[MJB_MAXQ];
  for (int i = 0; i < n; i++) xi_r[i] = xr[i];
  xi_r[n] = *zr;
  matvec(a->Phi, q, xi_r, q, nxt);
  for (int i = 0; i < q; i++) nxt[i] = nxt[i] + a->Gam[i] * mu;
  for (int i = 0; i < n; i++) xr[i] = nxt[i];
  *zr = nxt[n];
  *z = *z + dt * (y - mu);
  if (on) {
    if (a->law == L_SIGMA_MOD || a->law == L_E_MOD) leak_weights(a, W, Y, e_PB, dt);
    else advance_weights(a, W, Y, dt);
  }
  return u;
}

/* L1AdaptiveLaw.step (mjbench/laws/l1_adaptive.py): aux = [xi_hat (q), eta, u_ad, error_norm, active].
 *   xi = [x; z]; off, or the first period on: xi_hat = xi;  e = xi - xi_hat;  error_norm = |e|;
 *   u = -K1 x - K2 z + u_ad,  u_ad = eta when on, else 0;
 *   on: Y = Gamma sigma (e^T P Bbar), theta by advance_weights (the thesis' projection sub-steps),
 *       f = theta+^T sigma, xi_hat+ = (Phi_p xi_hat + Gam_p mu) + Gb (u_ad + f), eta+ = lp_a eta + lp_b (-f);
 *   then x_r, z_r, z as Table 2.1's agent (thesis_step with adaptation off).
 * Returns u (V); the message and the reference are y_r = C x_r, as the thesis family's. */
static double l1_step(const mjbAgent* a, double* st, const double* x, const double* recv, double y0k, int on,
                      double dt) {
  int n = a->n, q = a->q, s = a->s;
  double* xr = st + a->off_xr;
  double* zr = st + a->off_zr;
  double* z = st + a->off_z;
  double* W = st + a->off_w;
  double* xh = st + a->off_aux;
  double* eta = xh + q;
  double* uad = xh + q + 1;
  double* enorm = xh + q + 2;
  double* active = xh + q + 3;

  double total = numpy_sum(a->in_w, a->nin) + (double)a->k_leader;
  double acc = 0.0;
  for (int j = 0; j < a->nin; j++) acc = acc + a->in_w[j] * recv[j];
  if (a->k_leader) acc = acc + y0k;
  double mu = acc / total;

  double sigma[MJB_MAXQ], xi[MJB_MAXQ], e[MJB_MAXQ];
  sigma[0] = 1.0;
  for (int i = 0; i < n; i++) sigma[i + 1] = x[i];
  for (int i = 0; i < n; i++) xi[i] = x[i];
  xi[n] = *z;
  if (!(on && *active != 0.0)) memcpy(xh, xi, sizeof(double) * q);
  *active = on ? 1.0 : 0.0;
  for (int i = 0; i < q; i++) e[i] = xi[i] - xh[i];
  *enorm = sqrt(dot(e, e, q));
  double u_ad = on ? *eta : 0.0;
  double u = -dot(a->K1, x, n) - a->K2 * (*z);
  u = u + u_ad;
  if (on) {
    double v[MJB_MAXQ], Gs[MJB_MAXQ], Y[MJB_MAXQ], nxt[MJB_MAXQ];
    vecmat(e, a->P, q, v);
    double e_PB = dot(v, a->Bbar, q);
    matvec(a->Gamma, s, sigma, s, Gs);
    for (int i = 0; i < s; i++) Y[i] = Gs[i] * e_PB;
    advance_weights(a, W, Y, dt);
    double f = dot(W, sigma, s);
    matvec(a->Phi_p, q, xh, q, nxt);
    for (int i = 0; i < q; i++) xh[i] = (nxt[i] + a->Gam_p[i] * mu) + a->Gb[i] * (u_ad + f);
    *eta = a->lp_a * (*eta) + a->lp_b * -f;
  }
  *uad = u_ad;

  double y = dot(a->C, x, n);
  double xi_r[MJB_MAXQ], nr[MJB_MAXQ];
  for (int i = 0; i < n; i++) xi_r[i] = xr[i];
  xi_r[n] = *zr;
  matvec(a->Phi, q, xi_r, q, nr);
  for (int i = 0; i < q; i++) nr[i] = nr[i] + a->Gam[i] * mu;
  for (int i = 0; i < n; i++) xr[i] = nr[i];
  *zr = nr[n];
  *z = *z + dt * (y - mu);
  return u;
}

/* ConsensusLaw.step (mjbench/laws/consensus.py):
 *   r = (sum_j a_ij y_j + k_i y0) / (d_i + k_i)   (neighbour_average: a Python loop, no fma)
 *   u = -K1 x + (K1 C^T) r - K2 z,  z+ = z + T (y - r),  y = C x,
 * broadcasting y; the reference is r. Returns u (V). */
static double consensus_step(const mjbAgent* a, double* st, const double* x, const double* recv, double y0k,
                             double dt, double* ref) {
  int n = a->n;
  double* z = st + a->off_z;
  double total = numpy_sum(a->in_w, a->nin) + (double)a->k_leader; /* float(np.sum(weights)) + k_i */
  double acc = 0.0;
  for (int j = 0; j < a->nin; j++) acc = acc + a->in_w[j] * recv[j];
  if (a->k_leader) acc = acc + y0k;
  double r = acc / total;
  double y = dot(a->C, x, n);
  double u = -dot(a->K1, x, n) + a->feedforward * r - a->K2 * (*z);
  *z = *z + dt * (y - r);
  st[a->off_aux] = y;     /* the message (out) */
  st[a->off_aux + 1] = r; /* ConsensusLaw.r */
  *ref = r;
  return u;
}

/* LearnedPolicyLaw.step = ResidualPolicy.control (mjbench/laws/learned.py): the consensus step
 * plus u_res = g tanh(sum_j w2_j tanh(W1_j . f + b1_j) + b2), the sum over j left to right from
 * 0.0, f_k = v_k * s_k with v = e = y - r, z (before its update) or x[i]; tanh is libm's
 * (math.tanh). Broadcasts y; the reference is r. Returns u (V). */
static double learned_step(const mjbAgent* a, double* st, const double* x, const double* recv, double y0k,
                           double dt, double* ref) {
  int n = a->n, m = a->nfeat;
  double* z = st + a->off_z;
  double total = numpy_sum(a->in_w, a->nin) + (double)a->k_leader;
  double acc = 0.0;
  for (int j = 0; j < a->nin; j++) acc = acc + a->in_w[j] * recv[j];
  if (a->k_leader) acc = acc + y0k;
  double r = acc / total;
  double y = dot(a->C, x, n);
  double u = -dot(a->K1, x, n) + a->feedforward * r - a->K2 * (*z);
  double e = y - r;
  double f[MJB_MAXQ + 2];
  for (int k = 0; k < m; k++) {
    int src = a->feat_src[k];
    double v = src == -1 ? e : (src == -2 ? *z : x[src]);
    f[k] = v * a->feat_scale[k];
  }
  double act = 0.0;
  for (int j = 0; j < a->nhid; j++) {
    double s = dot(a->W1 + (size_t)j * m, f, m);
    act = act + a->w2[j] * tanh(s + a->b1[j]);
  }
  act = act + a->b2;
  double u_res = a->res_gain * tanh(act);
  u = u + u_res;
  *z = *z + dt * (y - r);
  st[a->off_aux] = y;         /* the message (out) */
  st[a->off_aux + 1] = r;     /* ResidualPolicy.r */
  st[a->off_aux + 2] = u_res; /* ResidualPolicy.u_res */
  *ref = r;
  return u;
}

/* CentralizedLQRLaw.step (mjbench/laws/centralized.py): every agent's readings x_j and the
 * leader's y0 (as delivered to this agent);
 *   X = [x_1 - C_1^T y0, ..., x_N - C_N^T y0, z_1, ..., z_N],  u = -row . X,
 *   z_j+ = z_j + T (C_j x_j - y0) for every j (this agent's copies),
 * broadcasting its own y = C x; the reference is y0. Returns u (V).
 * row . X is dot() (ordered.dot in the reference): bit for bit with any number of carts. */
static double lqr_step(const mjbNet* net, const mjbAgent* a, double* st, int index, double y0k, double dt,
                       double* ref) {
  int N = net->nagent;
  double* z_all = st + a->off_aux + 1;
  double X[a->nrow > 0 ? a->nrow : 1];
  int p = 0, c = 0;
  for (int j = 0; j < N; j++) {
    const mjbAgent* b = net->agents + j;
    const double* xj = st + b->off_meas;
    for (int i = 0; i < b->n; i++) X[p++] = xj[i] - a->C_all[c + i] * y0k; /* x_j - C_j * y0 */
    c += b->n;
  }
  for (int j = 0; j < N; j++) X[p++] = z_all[j];
  double u = -dot(a->row, X, a->nrow);
  double own = 0.0;
  c = 0;
  for (int j = 0; j < N; j++) {
    const mjbAgent* b = net->agents + j;
    double yj = dot(a->C_all + c, st + b->off_meas, b->n);
    if (j == index) own = yj;
    z_all[j] = z_all[j] + dt * (yj - y0k);
    c += b->n;
  }
  st[a->off_aux] = own; /* the message (out) */
  *ref = y0k;
  return u;
}

/* Steps 1-2 of a tick at t (NetworkDispatcher.read_and_send and .deliver): every agent's readings
 * (after the sensor faults) into its meas slot, the messages broadcast at the previous tick into
 * the record, and what each agent receives through the link faults: recv, agent k's in-neighbours'
 * messages from offset nin_0 + ... + nin_{k-1}, and y0k[k], y0 as delivered if k_i = 1 (else 0).
 * (Each delivery only touches its own link's state, so delivering to every agent before any law
 * steps gives what delivering agent by agent does.) */
static void tick_sense(const mjbNet* net, double* st, const mjData* d, double t, double* recv, double* y0k) {
  int N = net->nagent;
  double* prev = st + net->off_prev;
  double* vel = st + net->off_vel;
  double* msg = st + net->off_rec_msg;

  /* 1. sensors: quantized encoders, the sensor faults, Tustin derivative filter (CartSensors.measure) */
  int nchan = net->nchan;
  double pos[nchan > 0 ? nchan : 1];
  for (int ch = 0; ch < nchan; ch++) {
    double exact = d->qpos[net->qpos_adr[ch]];
    if (net->ideal) {
      pos[ch] = exact;
    } else {
      double r = net->resolution[ch];
      pos[ch] = floor(exact / r + 0.5) * r;
    }
  }
  if (net->nfault) corrupt_readings(net, st, t, pos);
  for (int k = 0; k < N; k++) {
    const mjbAgent* a = net->agents + k;
    double* x = st + a->off_meas;
    for (int c = 0; c < a->nchan; c++) {
      int ch = a->chan0 + c;
      double p = pos[ch], v;
      if (net->ideal) {
        v = d->qvel[net->dof_adr[ch]];
      } else if (net->filt_order == 2) {
        double* prev2 = st + net->off_prev2;
        double* vel2 = st + net->off_vel2;
        v = net->filt_b0[ch] * (p - prev2[ch]) - net->filt_a1[ch] * vel[ch] - net->filt_a2[ch] * vel2[ch];
        prev2[ch] = prev[ch];
        prev[ch] = p;
        vel2[ch] = vel[ch];
        vel[ch] = v;
      } else {
        v = net->filt_a[ch] * vel[ch] + net->filt_b[ch] * (p - prev[ch]);
        vel[ch] = v;
        prev[ch] = p;
      }
      x[c] = p;
      x[a->nchan + c] = v;
    }
  }

  /* 2. the messages every agent broadcast at the previous tick (the thesis family's y_rj = C x_rj,
   * the others' stored out) and the leader's y0, all at t */
  for (int k = 0; k < N; k++) {
    const mjbAgent* a = net->agents + k;
    if (a->law == L_CONSENSUS || a->law == L_LQR_CENTRALIZED || a->law == L_LEARNED || a->law == L_EXTERNAL)
      msg[k] = st[a->off_aux];
    else msg[k] = dot(a->C, st + a->off_xr, a->n);
  }
  double y0 = st[net->off_y0];
  double sent[N > 0 ? N : 1];
  if (net->nfault) send_messages(net, st, t, msg, y0, sent);
  else for (int k = 0; k < N; k++) sent[k] = msg[k];

  /* 3. what each agent receives: its in-neighbours' messages (and y0 if k_i = 1) through the link faults */
  int off = 0;
  for (int k = 0; k < N; k++) {
    const mjbAgent* a = net->agents + k;
    for (int j = 0; j < a->nin; j++) {
      double m_j = sent[a->in_idx[j]];
      if (net->nfault && a->in_link[j] >= 0) m_j = deliver(net, st, t, a->in_link[j], m_j);
      recv[off + j] = m_j;
    }
    y0k[k] = 0.0;
    if (a->k_leader) y0k[k] = (net->nfault && a->leader_link >= 0) ? deliver(net, st, t, a->leader_link, y0) : y0;
    off += a->nin;
  }
}

/* ---------------------------------------------------------------- the safety filter */

/* CartAcceleration.coefficients (mjbench/safety/model.py): a = f + b u on the agent's nominal
 * model, from its readings s ([x, theta, xdot, thetadot] or [x, xdot]), in its order. sin and cos
 * are libm's, as Python's math.sin and math.cos. */
static void cart_acceleration(const double* M, const double* s, double xd, double* f, double* b) {
  double J_eq = M[1], B_e = M[2], b_u = M[3];
  if (M[0] == 0.0) {
    *f = -B_e * xd / J_eq;
    *b = b_u / J_eq;
    return;
  }
  double theta = s[1], thd = s[3];
  double m = M[4], l = M[5], J_p = M[6], B_p = M[7], g = M[8];
  double sn = sin(theta), c = cos(theta);
  double rod = J_p + m * l * l;
  double D = (J_eq + m) * rod - m * m * l * l * c * c;
  *f = (rod * (-B_e * xd - m * l * sn * thd * thd) + m * l * c * (m * g * l * sn - B_p * thd)) / D;
  *b = rod * b_u / D;
}

/* CbfSafetyFilter._allowed: A(d, w) = a_b (alpha h - w) / w, h = d - w^2 / (2 a_b). */
static double cbf_allowed(double alpha, double d, double w, double brake) {
  double h = d - w * w / (2.0 * brake);
  return brake * (alpha * h - w) / w;
}

/* CbfSafetyFilter._pair_allowed: each cart's half of pair p's allowed closing acceleration. */
static double cbf_pair_allowed(const mjbFilter* F, const double* gaps, const double* rates, int p) {
  double w = -rates[p];
  return 0.5 * cbf_allowed(F->alpha, gaps[p] - F->spacing_m, w, 2.0 * F->brake);
}

/* CbfSafetyFilter._acted: the counters, and a new episode (a record) unless the agent's open one
 * acted within episode_gap. */
static void cbf_acted(const mjbFilter* F, double* st, int k, double t, double change, int which, double period) {
  double* ag = st + F->off + 2 + 2 * F->npair + (size_t)k * MJB_FA;
  ag[FA_ACTIVE] = 1.0;
  ag[FA_ACTIVE_TICKS] = ag[FA_ACTIVE_TICKS] + 1.0;
  ag[FA_INTEGRAL] = ag[FA_INTEGRAL] + change * period;
  if (change > ag[FA_MAX_CHANGE]) ag[FA_MAX_CHANGE] = change;
  if (ag[FA_OPEN] != 0.0 && t - ag[FA_LAST] <= F->episode_gap + 1e-9) {
    ag[FA_LAST] = t;
    return;
  }
  double previous_last = ag[FA_OPEN] != 0.0 ? ag[FA_LAST] : NAN;
  ag[FA_OPEN] = 1.0;
  ag[FA_START] = t;
  ag[FA_LAST] = t;
  ag[FA_WHICH] = (double)which;
  double* written = st + F->off + 1;
  long long j = (long long)(*written);
  double* rec = st + F->off_ring + (size_t)(j % F->capacity) * MJB_FREC;
  rec[0] = t;
  rec[1] = (double)k;
  rec[2] = (double)which;
  rec[3] = change;
  rec[4] = previous_last;
  *written = (double)(j + 1);
}

/* Step 4b of the tick: CbfSafetyFilter.apply on u (the laws' voltages, in place), at t. */
static void safety_filter(const mjbNet* net, double* st, const mjData* d, double t, double* u) {
  const mjbFilter* F = net->filter;
  int N = net->nagent, P = F->npair;
  double x_true[N > 0 ? N : 1], true_gaps[P > 0 ? P : 1];
  for (int k = 0; k < N; k++) x_true[k] = F->start[k] + d->qpos[net->slide_qpos[k]];
  for (int p = 0; p < P; p++) {
    int l = F->pair_left[p], r = F->pair_right[p];
    true_gaps[p] = (x_true[r] - F->half_len[r]) - (x_true[l] + F->half_len[l]);
  }
  double* head = st + F->off;
  double* gaps = head + 2;
  double* rates = gaps + P;
  if (F->spacing && P) {
    double res = F->resolution;
    for (int p = 0; p < P; p++) {
      double g = true_gaps[p];
      double reading = isfinite(g) ? floor(g / res + 0.5) * res : g;
      rates[p] = F->rate_a[p] * rates[p] + F->rate_b[p] * (reading - gaps[p]); /* update_floats */
      gaps[p] = reading;
    }
  }
  /* the filter's own velocity of each cart: DerivativeFilter.update_floats on the position readings,
   * at rest on the first ones */
  for (int k = 0; k < N; k++) {
    double* ag = rates + P + (size_t)k * MJB_FA;
    double p = (st + net->agents[k].off_meas)[0];
    if (head[0] == 0.0) { ag[FA_PREV_X] = p; ag[FA_VEL] = 0.0; }
    ag[FA_VEL] = F->vel_a[k] * ag[FA_VEL] + F->vel_b[k] * (p - ag[FA_PREV_X]);
    ag[FA_PREV_X] = p;
  }
  head[0] = head[0] + 1.0; /* ticks */
  double limit = net->voltage_limit;
  for (int k = 0; k < N; k++) {
    double* ag = rates + P + (size_t)k * MJB_FA;
    /* _margins: the true end margin and spacing reached */
    double margin = F->half_track - F->half_len[k] - fabs(x_true[k]);
    if (margin < ag[FA_MIN_END]) ag[FA_MIN_END] = margin;
    int near[2] = {F->right_pair[k], F->left_pair[k]};
    for (int i = 0; i < 2; i++)
      if (near[i] >= 0 && true_gaps[near[i]] < ag[FA_MIN_SPACING]) ag[FA_MIN_SPACING] = true_gaps[near[i]];
    const double* s = st + net->agents[k].off_meas;
    double v = ag[FA_VEL];
    double f, b;
    cart_acceleration(F->model + (size_t)k * 9, s, v, &f, &b);
    double x = F->start[k] + s[0];
    double uk = u[k];
    if (!(isfinite(uk) && isfinite(f) && isfinite(x) && isfinite(v))) {
      ag[FA_ACTIVE] = 0.0;
      continue;
    }
    double hi = INFINITY, lo = -INFINITY;
    int hi_name = 0, lo_name = 0;
    if (v > 0.0) {
      hi = (cbf_allowed(F->alpha, F->upper_x[k] - x, v, F->brake) - f) / b;
    } else if (v < 0.0) {
      lo = (-cbf_allowed(F->alpha, x + F->upper_x[k], -v, F->brake) - f) / b;
      lo_name = 1;
    }
    if (F->spacing) {
      int p = F->right_pair[k];
      if (p >= 0 && rates[p] < 0.0) {
        int j = F->pair_right[p]; /* at its right wall, the neighbour cannot give its half */
        int pinned = F->upper_x[j] - (x + F->half_len[k] + gaps[p] + F->half_len[j]) <= 0.0;
        double bound = ((pinned ? 2.0 : 1.0) * cbf_pair_allowed(F, gaps, rates, p) - f) / b;
        if (bound < hi) { hi = bound; hi_name = 2; }
      }
      p = F->left_pair[k];
      if (p >= 0 && rates[p] < 0.0) {
        int j = F->pair_left[p];
        int pinned = (x - F->half_len[k] - gaps[p] - F->half_len[j]) + F->upper_x[j] <= 0.0;
        double bound = (-(pinned ? 2.0 : 1.0) * cbf_pair_allowed(F, gaps, rates, p) - f) / b;
        if (bound > lo) { lo = bound; lo_name = 3; }
      }
    }
    double clipped = uk < -limit ? -limit : (uk > limit ? limit : uk);
    if (lo <= clipped && clipped <= hi) {
      ag[FA_ACTIVE] = 0.0;
      continue;
    }
    double target;
    int which;
    if (lo > hi && (hi_name == 0) != (lo_name == 1)) { /* a stop against a spacing bound: the stop */
      target = hi_name == 0 ? hi : lo;
      which = hi_name == 0 ? 0 : 1;
      ag[FA_INFEASIBLE] = ag[FA_INFEASIBLE] + 1.0;
    } else if (lo > hi) {
      target = 0.5 * (lo + hi);
      which = 4;
      ag[FA_INFEASIBLE] = ag[FA_INFEASIBLE] + 1.0;
    } else if (clipped > hi) {
      target = hi;
      which = hi_name;
    } else {
      target = lo;
      which = lo_name;
    }
    target = target < -limit ? -limit : (target > limit ? limit : target);
    if (target == clipped) { /* the bound lies beyond the voltage limit */
      ag[FA_ACTIVE] = 0.0;
      continue;
    }
    u[k] = target;
    cbf_acted(F, st, k, t, fabs(target - clipped), which, net->period);
  }
}

/* Step 5 of the tick recorded in st (its t = tick T), from the commanded voltages ucmd and the
 * references ref in the state: the actuator faults, the clip to the DAC range, the voltages held in
 * d->ctrl, the latest record, the leader's advance from t to t + T and the log row. */
static void tick_finish(const mjbInstance* inst, double* st, const mjModel* m, mjData* d, int any_on) {
  const mjbNet* net = inst->net;
  int N = net->nagent;
  long long tick = (long long)st[net->off_tick];
  double t = (double)tick * net->period;
  double y0 = st[net->off_y0];
  double* volt = st + net->off_rec_volt;
  double* ucmd = st + net->off_rec_ucmd;
  double* ref = st + net->off_rec_ref;

  /* the actuator faults, then the clip to the DAC range (np.clip keeps NaN), and hold */
  double applied[N > 0 ? N : 1];
  for (int k = 0; k < N; k++) applied[k] = ucmd[k];
  if (net->filter) safety_filter(net, st, d, t, applied);
  double* ufilt = st + net->off_rec_ufilt; /* the filter's output, for the run log's u_filtered_v */
  for (int k = 0; k < N; k++) ufilt[k] = applied[k];
  if (net->nfault) actuate(net, t, applied);
  double lim = net->voltage_limit;
  for (int k = 0; k < N; k++) {
    double v = applied[k];
    if (v < -lim) v = -lim;
    if (v > lim) v = lim;
    volt[k] = v;
    d->ctrl[net->agents[k].actuator] = v;
  }

  /* the latest record, then the leader advances from t to t + T */
  double cmd = command_value(net, t);
  st[net->off_rec_time] = t;
  st[net->off_rec_y0] = y0;
  st[net->off_rec_cmd] = cmd;
  st[net->off_rec_adapt] = (double)any_on;
  st[net->off_y0] = net->leader_decay * y0 + (1.0 - net->leader_decay) * cmd;

  /* the log row of this tick (the Recorder's fields) */
  if (inst->log && inst->log_cols >= 4 + 5 * N && tick % inst->log_every == 0) {
    long long row = tick / inst->log_every;
    if (row < inst->log_rows) {
      double* r = inst->log + (size_t)row * (size_t)inst->log_cols;
      r[0] = t;
      r[1] = y0;
      r[2] = cmd;
      r[3] = (double)any_on;
      for (int k = 0; k < N; k++) {
        const mjbAgent* a = net->agents + k;
        const double* W = st + a->off_w;
        r[4 + k] = d->qpos[net->slide_qpos[k]];
        r[4 + N + k] = ref[k];
        r[4 + 2 * N + k] = net->hinge_qpos[k] >= 0 ? d->qpos[net->hinge_qpos[k]] : NAN;
        r[4 + 3 * N + k] = volt[k];
        r[4 + 4 * N + k] = a->has_weights ? sqrt(dot(W, W, a->s)) : NAN;
      }
      if (inst->span_len > 0) {
        long long need = 4 + 5 * N + inst->span_len + 1 + m->nq + 2 * m->nv + m->na + m->nu;
        if (inst->log_cols >= need) {
          double* o = r + 4 + 5 * N;
          memcpy(o, st + inst->span_start, (size_t)inst->span_len * sizeof(double));
          o += inst->span_len;
          *o++ = d->time; /* then mj_getState's order for TIME|QPOS|QVEL|ACT|WARMSTART|CTRL */
          memcpy(o, d->qpos, (size_t)m->nq * sizeof(double));
          o += m->nq;
          memcpy(o, d->qvel, (size_t)m->nv * sizeof(double));
          o += m->nv;
          if (m->na) memcpy(o, d->act, (size_t)m->na * sizeof(double));
          o += m->na;
          memcpy(o, d->qacc_warmstart, (size_t)m->nv * sizeof(double));
          o += m->nv;
          memcpy(o, d->ctrl, (size_t)m->nu * sizeof(double));
        }
      }
    }
  }
}

static int total_in(const mjbNet* net) {
  int total = 0;
  for (int k = 0; k < net->nagent; k++) total += net->agents[k].nin;
  return total;
}

/* One control period starting at t: NetworkDispatcher.tick (tick_sense, each agent's law, tick_finish). */
static void network_tick(const mjbInstance* inst, double* st, const mjModel* m, mjData* d) {
  const mjbNet* net = inst->net;
  int N = net->nagent;
  double t = st[net->off_tick] * net->period;
  double* msg = st + net->off_rec_msg;
  double* ucmd = st + net->off_rec_ucmd;
  double* ref = st + net->off_rec_ref;
  int nrecv = total_in(net);
  double recv_all[nrecv > 0 ? nrecv : 1];
  double y0k_all[N > 0 ? N : 1];
  tick_sense(net, st, d, t, recv_all, y0k_all);
  int any_on = 0;
  double dt = net->period;

  /* 4. each agent's law's step: u, and its states over the period */
  int off = 0;
  for (int k = 0; k < N; k++) {
    const mjbAgent* a = net->agents + k;
    const double* x = st + a->off_meas;
    const double* recv = recv_all + off;
    double y0k = y0k_all[k];
    off += a->nin;
    int on = adaptation_on(a, t);
    any_on = any_on || on;
    double u, reference = msg[k];
    if (a->law == L_CONSENSUS) u = consensus_step(a, st, x, recv, y0k, dt, &reference);
    else if (a->law == L_LQR_CENTRALIZED) u = lqr_step(net, a, st, k, y0k, dt, &reference);
    else if (a->law == L_LEARNED) u = learned_step(a, st, x, recv, y0k, dt, &reference);
    else if (a->law == L_L1_ADAPTIVE) u = l1_step(a, st, x, recv, y0k, on, dt);
    else if (a->law == L_EXTERNAL) u = NAN; /* stepped from Python between mjb_lockstep_sense and _finish */
    else u = thesis_step(a, st, x, recv, y0k, on, dt);
    ucmd[k] = u;
    ref[k] = reference;
  }
  tick_finish(inst, st, m, d, any_on);
}

/* ---------------------------------------------------------------- lockstep */

/* R runs of one network shape (the same agents, sizes and links; their own parameters, faults and
 * states) whose agents are L_EXTERNAL, stepped in lockstep by mjbench/batch/lockstep.py: each tick,
 * mjb_lockstep_sense for all runs, the Python laws once per agent for all runs, mjb_lockstep_finish
 * for all runs, then every run's physics steps (no mjcb_control: computing the tick before mj_step
 * is what the callback does inside it, after the position and velocity stages, which change
 * neither qpos, qvel nor time). Run r: instance insts[r], state states + r * stride, model
 * models[r], data datas[r]; runs with alive[r] == 0 are left alone. The arrays exchanged with
 * Python are agent-major, each agent's block (R x width) contiguous, run r in row r. */

/* Phase 1: the tick that contains d->time starts (the state's last tick set to it), then
 * tick_sense. Out: meas, agent k's block R x n_k at R * (n_0 + ... + n_{k-1}); recv, R x nin_k at
 * R * (nin_0 + ... + nin_{k-1}); leader (N x R), y0 as delivered, NaN where k_i = 0. Returns the
 * tick, or -1 if no run is alive, -2 if the runs are not at the same tick (or a run's model is
 * not the one its parameters were built for). */
long long mjb_lockstep_sense(int R, const mjbInstance* insts, double* states, long long stride,
                             const mjModel* const* models, mjData* const* datas, const unsigned char* alive,
                             double* meas, double* recv, double* leader) {
  long long common = -1;
  for (int r = 0; r < R; r++) {
    if (!alive[r]) continue;
    const mjbNet* net = insts[r].net;
    const mjModel* m = models[r];
    mjData* d = datas[r];
    double* st = states + (size_t)r * (size_t)stride;
    if (m->nq != net->nq || m->nv != net->nv || m->nu != net->nu) return -2;
    long long tick = (long long)floor(d->time / net->period + 1e-6);
    if (common < 0) common = tick;
    else if (tick != common) return -2;
    st[net->off_tick] = (double)tick;
    int N = net->nagent;
    int nrecv = total_in(net);
    double recv_r[nrecv > 0 ? nrecv : 1];
    double y0k[N > 0 ? N : 1];
    tick_sense(net, st, d, (double)tick * net->period, recv_r, y0k);
    long long moff = 0, roff = 0;
    for (int k = 0; k < N; k++) {
      const mjbAgent* a = net->agents + k;
      memcpy(meas + moff * R + (size_t)r * a->n, st + a->off_meas, (size_t)a->n * sizeof(double));
      if (a->nin) memcpy(recv + roff * R + (size_t)r * a->nin, recv_r + roff, (size_t)a->nin * sizeof(double));
      leader[(size_t)k * R + r] = a->k_leader ? y0k[k] : NAN;
      moff += a->n;
      roff += a->nin;
    }
  }
  return common;
}

/* Phase 2, after the laws: volt, msg, ref (N x R) the voltages the laws ask for, the messages they
 * broadcast and their references (NaN: none); any_on the adaptation flag of the record. Each run:
 * the L_EXTERNAL agents keep their message (the next tick's), the commands go to the record, then
 * tick_finish (actuator faults, clip, ctrl, leader, log row). */
void mjb_lockstep_finish(int R, const mjbInstance* insts, double* states, long long stride,
                         const mjModel* const* models, mjData* const* datas, const unsigned char* alive,
                         const double* volt, const double* msg, const double* ref, int any_on) {
  for (int r = 0; r < R; r++) {
    if (!alive[r]) continue;
    const mjbNet* net = insts[r].net;
    double* st = states + (size_t)r * (size_t)stride;
    double* ucmd = st + net->off_rec_ucmd;
    double* rec_ref = st + net->off_rec_ref;
    for (int k = 0; k < net->nagent; k++) {
      const mjbAgent* a = net->agents + k;
      ucmd[k] = volt[(size_t)k * R + r];
      rec_ref[k] = ref[(size_t)k * R + r];
      if (a->law == L_EXTERNAL) st[a->off_aux] = msg[(size_t)k * R + r];
    }
    tick_finish(insts + r, st, models[r], datas[r], any_on);
  }
}

/* ---------------------------------------------------------------- the callbacks */

/* Tick if a new control period has begun; return 1 if it did. */
static int tick_if_due(const mjbInstance* inst, double* st, const mjModel* m, mjData* d, long long* tick_out) {
  const mjbNet* net = inst->net;
  if (m->nq != net->nq || m->nv != net->nv || m->nu != net->nu) return 0; /* not the plant it was built for */
  /* the period that contains d->time (MuJoCo calls this on every mj_forward) */
  long long tick = (long long)floor(d->time / net->period + 1e-6);
  if ((double)tick <= st[net->off_tick]) return 0; /* same period: keep the held voltages */
  st[net->off_tick] = (double)tick;
  network_tick(inst, st, m, d);
  *tick_out = tick;
  return 1;
}

static double* slot_state(const mjbSlot* slot, const mjModel* m, mjData* d) {
  if (!slot->inst) return NULL;
  if (slot->state) return slot->state;
  if (m->nuserdata < slot->inst->net->state_size || d->userdata[0] != MJB_MAGIC) return NULL;
  return d->userdata;
}

static int slot_control(int k, const mjModel* m, mjData* d, int allow_hook) {
  mjbSlot* slot = g_slot + k;
  double* st = slot_state(slot, m, d);
  long long tick;
  if (!st || !tick_if_due(slot->inst, st, m, d, &tick)) return 0;
  if (allow_hook && slot->hook && tick % slot->hook_every == 0) {
    int rc = slot->hook();
    if (rc == 2 && slot->interrupt) slot->interrupt();
    else if (rc != 0) mju_error("%s", slot->error[0] ? slot->error : "mjbench: the on_tick hook failed");
  }
  return 1;
}

/* One tick at d's time, called from Python (FastNetworkDispatcher.__call__): no hook. */
int mjb_slot_call(int k, const mjModel* m, mjData* d) {
  if (k < 0 || k >= MJB_NSLOTS) return 0;
  return slot_control(k, m, d, 0);
}

#define MJB_SLOT_CALLBACK(k) \
  void mjb_control_##k(const mjModel* m, mjData* d) { slot_control(k, m, d, 1); }
MJB_SLOT_CALLBACK(0) MJB_SLOT_CALLBACK(1) MJB_SLOT_CALLBACK(2) MJB_SLOT_CALLBACK(3)
MJB_SLOT_CALLBACK(4) MJB_SLOT_CALLBACK(5) MJB_SLOT_CALLBACK(6) MJB_SLOT_CALLBACK(7)
MJB_SLOT_CALLBACK(8) MJB_SLOT_CALLBACK(9) MJB_SLOT_CALLBACK(10) MJB_SLOT_CALLBACK(11)
MJB_SLOT_CALLBACK(12) MJB_SLOT_CALLBACK(13) MJB_SLOT_CALLBACK(14) MJB_SLOT_CALLBACK(15)

/* The mujoco.batch callback: the state is each simulation's userdata, its instance userdata[1]. */
void mjb_control_batch(const mjModel* m, mjData* d) {
  if (m->nuserdata < 2 || d->userdata[0] != MJB_MAGIC) return;
  int k = (int)d->userdata[1];
  if (k < 0 || k >= g_nbatch) return;
  const mjbInstance* inst = g_batch + k;
  if (m->nuserdata < inst->net->state_size) return;
  long long tick;
  tick_if_due(inst, d->userdata, m, d, &tick);
}

/* ---------------------------------------------------------------- the run monitor's quick look */

/* What needs the run monitor's full check now (mjbench/adverse/monitors.py RunMonitor.check),
 * as bits: 1 a non-finite qpos, qvel or act; 2 |qpos[hinge[k]]| > limit for some k; 4
 * |ctrl[actuator[k]]| >= threshold for some k; 8 contacts present. *warnings: the sum of
 * MuJoCo's warning counters. One call instead of a dozen small numpy operations. */
int mjb_monitor_scan(const mjModel* m, const mjData* d, const int* hinge, int nhinge, double limit,
                     const int* actuator, int nact, double threshold, long long* warnings) {
  int bits = 0;
  for (int k = 0; k < m->nq; k++) if (!isfinite(d->qpos[k])) bits |= 1;
  for (int k = 0; k < m->nv; k++) if (!isfinite(d->qvel[k])) bits |= 1;
  for (int k = 0; k < m->na; k++) if (!isfinite(d->act[k])) bits |= 1;
  for (int k = 0; k < nhinge; k++) if (fabs(d->qpos[hinge[k]]) > limit) bits |= 2;
  for (int k = 0; k < nact; k++) if (fabs(d->ctrl[actuator[k]]) >= threshold) bits |= 4;
  if (d->ncon > 0) bits |= 8;
  long long total = 0;
  for (int k = 0; k < mjNWARNING; k++) total += d->warning[k].number;
  *warnings = total;
  return bits;
}

/* ---------------------------------------------------------------- the watched stepping loop */

/* MuJoCo's fatal errors inside mjb_step_watched: the Python bindings catch them only inside
 * their own calls, so the loop installs this handler (MuJoCo's documentation allows a longjmp
 * back to the caller) and restores the previous one before it returns. */
#include <setjmp.h>
#include <stdio.h>
static jmp_buf watched_escape;
static char watched_message[512];
static void watched_error(const char* message) {
  snprintf(watched_message, sizeof(watched_message), "%s", message ? message : "MuJoCo error");
  longjmp(watched_escape, 1);
}

/* Step a run in chunks of `chunk` physics steps (one watch period each), up to `max_chunks`
 * chunks, and stop after the first chunk whose end the Python watch must see
 * (mjbench/stepping/core.py RunCore.advance). After each chunk: the monitor's quick look
 * (mjb_monitor_scan: its bits 1, 2, 4, 8), the warning total against `warnings_seen` (16), a
 * non-finite commanded voltage in commanded[0..ncommanded) (32), the controller's tick
 * *tick >= stop_tick when stop_tick >= 0 (64: a fault event is due), and the safety filter's
 * ring counter *ring_written against ring_seen when ring_written is given (128). With none of
 * them the Python watch would find nothing and change nothing, so the loop goes on without it.
 * Returns the chunks taken; *why the reasons of the last (0: none, all taken quietly); -1 if a
 * MuJoCo error stopped a step (its message in error[0..error_size)). Called through ctypes,
 * the loop runs without the GIL; the control callback must not need Python. */
int mjb_step_watched(const mjModel* m, mjData* d, int chunk, int max_chunks,
                     const int* hinge, int nhinge, double limit, const int* actuator, int nact, double threshold,
                     long long warnings_seen, const double* commanded, int ncommanded,
                     const double* tick, double stop_tick, const double* ring_written, double ring_seen,
                     int* why, char* error, int error_size) {
  void (*previous)(const char*) = mju_user_error;
  volatile int taken = 0;
  *why = 0;
  if (setjmp(watched_escape)) {
    mju_user_error = previous;
    if (error && error_size > 0) snprintf(error, (size_t)error_size, "%s", watched_message);
    return -1;
  }
  mju_user_error = watched_error;
  while (taken < max_chunks) {
    for (int s = 0; s < chunk; s++) mj_step(m, d);
    taken++;
    long long total = 0;
    int bits = mjb_monitor_scan(m, d, hinge, nhinge, limit, actuator, nact, threshold, &total);
    if (total != warnings_seen) bits |= 16;
    for (int k = 0; k < ncommanded; k++) if (!isfinite(commanded[k])) bits |= 32;
    if (stop_tick >= 0 && *tick >= stop_tick) bits |= 64;
    if (ring_written && *ring_written != ring_seen) bits |= 128;
    if (bits) { *why = bits; break; }
  }
  mju_user_error = previous;
  return taken;
}

/* ---------------------------------------------------------------- the run log's forward pass */

/* The rest of each recorded step's mj_forward on a scratch mjData (mjbench/io/forces.py
 * AppliedForces.evaluate_rows). Row r: mj_setState(states + r * width, spec), then the
 * position, velocity, actuation, acceleration and constraint stages (none calls mjcb_control).
 * Out, per row: force[nu] = actuator_force, length[ntendon], velocity[ntendon] (tendon length
 * and velocity), dry[k] = efc_force[efc_rows[k]] for k < nrows, ncon[r], the geom pairs of its
 * first maxpairs contacts in pairs[r * 2 * maxpairs ...], and, where want_pose[r], geom_xpos
 * (ngeom x 3) and the geoms' orientations as quaternions (w x y z, mju_mat2Quat of geom_xmat;
 * ngeom x 4) in xpos / xquat at row r. Returns 0, or 1 if a row's
 * constraint rows efc_rows are not the cable tendons' frictionloss rows efc_ids (the caller
 * then takes its Python path for the block), or 2 if a row has more than maxpairs contacts. */
int mjb_forward_rows(const mjModel* m, mjData* d, const double* states, int T, int width, int spec,
                     const int* efc_rows, const int* efc_ids, int nrows,
                     double* force, double* length, double* velocity, double* dry,
                     int* ncon, int* pairs, int maxpairs, const unsigned char* want_pose, double* xpos, double* xquat) {
  for (int r = 0; r < T; r++) {
    mj_setState(m, d, states + (size_t)r * (size_t)width, spec);
    mj_fwdPosition(m, d);
    mj_fwdVelocity(m, d);
    mj_fwdActuation(m, d);
    mj_fwdAcceleration(m, d);
    mj_fwdConstraint(m, d);
    memcpy(force + (size_t)r * m->nu, d->actuator_force, (size_t)m->nu * sizeof(double));
    memcpy(length + (size_t)r * m->ntendon, d->ten_length, (size_t)m->ntendon * sizeof(double));
    memcpy(velocity + (size_t)r * m->ntendon, d->ten_velocity, (size_t)m->ntendon * sizeof(double));
    for (int k = 0; k < nrows; k++) {
      int row = efc_rows[k];
      if (row >= d->nefc || d->efc_type[row] != mjCNSTR_FRICTION_TENDON || d->efc_id[row] != efc_ids[k]) return 1;
      dry[(size_t)r * nrows + k] = d->efc_force[row];
    }
    ncon[r] = d->ncon;
    if (d->ncon > maxpairs) return 2;
    for (int c = 0; c < d->ncon; c++) {
      pairs[((size_t)r * maxpairs + c) * 2] = d->contact[c].geom[0];
      pairs[((size_t)r * maxpairs + c) * 2 + 1] = d->contact[c].geom[1];
    }
    if (want_pose && want_pose[r]) {
      memcpy(xpos + (size_t)r * 3 * m->ngeom, d->geom_xpos, (size_t)3 * m->ngeom * sizeof(double));
      for (int g = 0; g < m->ngeom; g++) mju_mat2Quat(xquat + ((size_t)r * m->ngeom + g) * 4, d->geom_xmat + 9 * g);
    }
  }
  return 0;
}
