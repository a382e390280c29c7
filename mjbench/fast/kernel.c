/* mjbench fast path: the network controller of thesis Table 2.1 as a C mjcb_control.
 *
 * This is a line-by-line port of the readable reference implementation
 * (mjbench/sim/dispatcher.py NetworkDispatcher, mjbench/platform/sensors.py,
 * mjbench/control/agent_law.py, mjbench/control/projection.py, mjbench/sim/leader.py,
 * mjbench/adverse/faults.py FaultInjector; the fault tables: mjbench/fast/faults.py).
 * Every floating-point operation is done in the order numpy does it, so that the
 * trajectory matches the reference to round-off (bit for bit where the BLAS order below
 * is the one numpy's OpenBLAS uses on the machine). Compiled with -ffp-contract=off: no
 * multiply-add is fused unless written as fma() here.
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
#define MJB_ABI 7              /* bump when a struct below changes (checked from Python) */
#define MJB_MAXQ 8             /* largest n + 1 (state + integrator) per agent */
#define MJB_PI 3.141592653589793 /* Python math.pi */

/* ---------------------------------------------------------------- parameters */

typedef struct {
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
} mjbAgent;

/* A fault (mjbench/adverse/faults.py FaultInjector, one entry of the scenario's faults). */
enum {
  F_SENSOR_BIAS = 0, F_SENSOR_DRIFT, F_SENSOR_NOISE, F_SENSOR_STUCK, F_SENSOR_DROPOUT,
  F_ACT_BIAS = 10, F_ACT_GAIN, F_ACT_SATURATION, F_ACT_DEADZONE,
  F_FALSE_REFERENCE = 20,
  F_LINK_DELAY = 30, F_LINK_CUT, F_LINK_LOSS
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
  double filt_a, filt_b;            /* first order: v = a v1 + b (p - p1) */
  int filt_order;                   /* 1 or 2 */
  double filt_b0, filt_a1, filt_a2; /* second order: v = b0 (p - p2) - a1 v1 - a2 v2 */
  /* timing, limits */
  double period;
  double voltage_limit;
  /* leader y0' = (-y0 + c) / tau, exact per period: y0+ = decay y0 + (1 - decay) c */
  double leader_decay;
  int cmd_kind;             /* 0 square, 1 step, 2 sine, 3 ramp, 4 constant */
  double cmd_amp, cmd_half, cmd_start, cmd_slope;
  int adapt_mode;           /* 0 off, 1 on, 2 switch */
  double switch_time;
  /* true-state indices for the log */
  const int* slide_qpos;    /* (nagent) */
  const int* hinge_qpos;    /* (nagent), -1 for a bare cart */
  /* state layout */
  int state_size;
  int off_tick, off_y0, off_prev, off_vel, off_prev2, off_vel2;
  int off_rec_time, off_rec_y0, off_rec_cmd, off_rec_adapt, off_rec_msg, off_rec_volt, off_rec_ucmd;
  /* faults (nfault = 0: none) */
  int nfault;
  const mjbFault* faults;
  int nlink;
  const mjbLink* links;
} mjbNet;

typedef struct {
  const mjbNet* net;
  double* log;        /* log_rows x log_cols (>= 4 + 5 nagent), or NULL */
  long long log_rows;
  long long log_every;
  long long log_cols;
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

/* ---------------------------------------------------------------- numpy's orders */
/* numpy hands these small products to OpenBLAS. ddot of short vectors is a sequential
 * fused multiply-add chain. For dgemv the order depends on the size; the ones below are
 * those of OpenBLAS 0.3.x's x86-64 kernels for the sizes the agents use (3 and 5), found
 * by comparing with numpy on random inputs (tests/test_fast_kernel.py checks them). Any
 * other size falls back to the ddot chain, which differs from numpy by round-off only. */

static double dot(const double* a, const double* b, int n) {
  double s = 0.0;
  for (int i = 0; i < n; i++) s = fma(a[i], b[i], s);
  return s;
}

/* y = A x, A (n x n) row-major with leading dimension lda (numpy: A @ x). */
static void matvec(const double* A, int lda, const double* x, int n, double* y) {
  for (int i = 0; i < n; i++) {
    const double* a = A + (size_t)i * lda;
    double r;
    if (n == 2) {
      r = fma(a[0], x[0], a[1] * x[1]);
    } else if (n == 3) {
      r = fma(a[2], x[2], fma(a[0], x[0], a[1] * x[1]));
    } else if (n == 4) {
      r = (a[0] * x[0] + a[2] * x[2]) + (a[1] * x[1] + a[3] * x[3]);
    } else if (n == 5) {
      r = fma(a[4], x[4], (a[0] * x[0] + a[2] * x[2]) + (a[1] * x[1] + a[3] * x[3]));
    } else {
      r = dot(a, x, n);
    }
    y[i] = r;
  }
}

/* y = x A, A (n x n) row-major (numpy: x @ A), y_j = sum_i x_i A_ij. */
static void vecmat(const double* x, const double* A, int n, double* y) {
  for (int j = 0; j < n; j++) {
    double r;
#define AT(i) A[(size_t)(i) * n + j]
    if (n == 4 || (n == 5 && j < 4)) {
      r = fma(AT(3), x[3], fma(AT(2), x[2], fma(AT(0), x[0], AT(1) * x[1])));
      if (n == 5) r = r + AT(4) * x[4];
    } else {
      r = 0.0;
      for (int i = 0; i < n; i++) r = fma(AT(i), x[i], r);
    }
#undef AT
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

static int adaptation_on(const mjbNet* net, double t) {
  if (net->adapt_mode == 0) return 0;
  if (net->adapt_mode == 1) return 1;
  return t >= net->switch_time - 1e-12;
}

/* ---------------------------------------------------------------- faults */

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
    if (f->kind > F_SENSOR_DROPOUT) continue;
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
    if (f->kind < F_ACT_BIAS || f->kind > F_ACT_DEADZONE || !fault_active(f, t)) continue;
    double v = u[f->target];
    switch (f->kind) {
      case F_ACT_BIAS: v = v + f->a; break;
      case F_ACT_GAIN: v = v * f->a; break;
      case F_ACT_SATURATION:
        v = (-f->a > v) ? -f->a : v; /* Python max(v, -limit) */
        v = (f->a < v) ? f->a : v;   /* Python min(., limit) */
        break;
      case F_ACT_DEADZONE: {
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

/* One control period starting at t: NetworkDispatcher.tick. */
static void network_tick(const mjbInstance* inst, double* st, mjData* d, long long tick, double t) {
  const mjbNet* net = inst->net;
  int N = net->nagent;
  double* prev = st + net->off_prev;
  double* vel = st + net->off_vel;
  double* msg = st + net->off_rec_msg;
  double* volt = st + net->off_rec_volt;
  double* ucmd = st + net->off_rec_ucmd;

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
        v = net->filt_b0 * (p - prev2[ch]) - net->filt_a1 * vel[ch] - net->filt_a2 * vel2[ch];
        prev2[ch] = prev[ch];
        prev[ch] = p;
        vel2[ch] = vel[ch];
        vel[ch] = v;
      } else {
        v = net->filt_a * vel[ch] + net->filt_b * (p - prev[ch]);
        vel[ch] = v;
        prev[ch] = p;
      }
      x[c] = p;
      x[a->nchan + c] = v;
    }
  }

  /* 2. messages y_rj = C x_rj and the leader's y0, all at t */
  for (int k = 0; k < N; k++) {
    const mjbAgent* a = net->agents + k;
    msg[k] = dot(a->C, st + a->off_xr, a->n);
  }
  double y0 = st[net->off_y0];
  double sent[N > 0 ? N : 1];
  if (net->nfault) send_messages(net, st, t, msg, y0, sent);
  else for (int k = 0; k < N; k++) sent[k] = msg[k];
  int on = adaptation_on(net, t);
  double dt = net->period;

  /* 3-4. each agent: u (eq. 2.17), then x_r, z_r, z, W over the period */
  for (int k = 0; k < N; k++) {
    const mjbAgent* a = net->agents + k;
    int n = a->n, q = a->q, s = a->s;
    const double* x = st + a->off_meas;
    double* xr = st + a->off_xr;
    double* zr = st + a->off_zr;
    double* z = st + a->off_z;
    double* W = st + a->off_w;
    double sigma[MJB_MAXQ];
    sigma[0] = 1.0;
    for (int i = 0; i < n; i++) sigma[i + 1] = x[i];

    double u = -dot(a->K1, x, n) - a->K2 * (*z);
    if (on) u = u - dot(W, sigma, s);

    /* mu = (sum_j a_ij y_rj + k_i y0) / (d_i + k_i) */
    double total = numpy_sum(a->in_w, a->nin) + (double)a->k_leader;
    double acc = 0.0;
    for (int j = 0; j < a->nin; j++) {
      double m_j = sent[a->in_idx[j]];
      if (net->nfault && a->in_link[j] >= 0) m_j = deliver(net, st, t, a->in_link[j], m_j);
      acc = fma(a->in_w[j], m_j, acc); /* a @ y_r (ddot) */
    }
    if (a->k_leader) acc = acc + ((net->nfault && a->leader_link >= 0) ? deliver(net, st, t, a->leader_link, y0) : y0);
    double mu = acc / total;

    double Y[MJB_MAXQ];
    if (on) {
      double xi[MJB_MAXQ], v[MJB_MAXQ], Gs[MJB_MAXQ];
      for (int i = 0; i < n; i++) xi[i] = x[i] - xr[i];
      xi[n] = *z - *zr;
      vecmat(xi, a->P, q, v);
      double e_PB = dot(v, a->Bbar, q);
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
    if (on) advance_weights(a, W, Y, dt);
    ucmd[k] = u;
  }

  /* the actuator faults, then the clip to the DAC range (np.clip keeps NaN), and hold */
  double applied[N > 0 ? N : 1];
  for (int k = 0; k < N; k++) applied[k] = ucmd[k];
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
  st[net->off_rec_adapt] = (double)on;
  st[net->off_y0] = net->leader_decay * y0 + (1.0 - net->leader_decay) * cmd;

  /* the log row of this tick (the Recorder's fields) */
  if (inst->log && inst->log_cols >= 4 + 5 * N && tick % inst->log_every == 0) {
    long long row = tick / inst->log_every;
    if (row < inst->log_rows) {
      double* r = inst->log + (size_t)row * (size_t)inst->log_cols;
      r[0] = t;
      r[1] = y0;
      r[2] = cmd;
      r[3] = (double)on;
      for (int k = 0; k < N; k++) {
        const mjbAgent* a = net->agents + k;
        const double* W = st + a->off_w;
        r[4 + k] = d->qpos[net->slide_qpos[k]];
        r[4 + N + k] = msg[k];
        r[4 + 2 * N + k] = net->hinge_qpos[k] >= 0 ? d->qpos[net->hinge_qpos[k]] : NAN;
        r[4 + 3 * N + k] = volt[k];
        r[4 + 4 * N + k] = sqrt(dot(W, W, a->s));
      }
    }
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
  network_tick(inst, st, d, tick, (double)tick * net->period);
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
