/* The trial loop's per-step work in C (bench/sim/trial/compiled.py loads it; state.py's
 * TrialState._run_python is the reference it must match step for step).
 *
 * One call runs steps [start, nsteps) of one TrialState._run: write the arm's target, mj_step,
 * the finger drive's ratchet (FingerDrive.step), the squeeze's peak pad force, the clock, and
 * the per-step checks. Every floating-point operation is the one the Python loop does, in the
 * same order (built with -ffp-contract=off, so no fused multiply-add changes a rounding), and
 * the checks' integer logic is the same. A step whose checks might end the trial (or whose
 * hook has work) is not judged here: the call returns with that step's physics done and its
 * checks left to Python (`pending`), which runs the reference checks on the same state and
 * either raises, as the Python loop would, or calls again from the next step. So every decision
 * that ends a trial, and its message, comes from the Python checks; this file only decides that
 * a step needs none (tests/test_compiled_loop.py compares the two loops' records). */

#include <setjmp.h>
#include <string.h>

#include <mujoco/mujoco.h>

enum { WATCH_NONE = 0, WATCH_GUARD = 1, WATCH_HOLDING = 2 };

/* Mirrored field by field by compiled.py's StepLoop (ctypes.Structure); keep them in step. */
typedef struct {
  /* the steps */
  int start, nsteps, n_arm;
  const double* goals;        /* nsteps x n_arm arm targets */
  const int* arm;             /* the arm's entries of d->ctrl */
  double dt;
  /* the finger drive (bench.sim.robot.gripper.FingerDrive) */
  int closing, opening;
  double close_t0, close_half0, open_t0, open_half0, close_speed, half_max, backlash, slack;
  int n_fingers;
  const int* finger_jnt;
  const int* finger_qadr;
  int pad_l, pad_r;           /* sensordata addresses of the pads' touch sensors */
  double peak;
  /* the penetration check (TrialState._check_penetration) */
  int found_adr, dist_adr;
  double max_pen, max_penetration;
  /* what a geom is: per geom, 1 or 0; contact bits 1 left finger, 2 right, 4 table, 8 arm */
  const unsigned char* is_obj;
  const unsigned char* is_robot;
  const int* bits_of;
  /* the watch */
  int watch;
  double interference, force_limit;   /* the approach guard */
  int grace, missing_l, missing_r, clear, obj_body;
  double z0, clear_height;            /* the holding watch */
  /* the first-touch hook of a cluttered trial: per geom, 1 where a touch ends the watch; NULL: off */
  const unsigned char* touch_target;
  /* out */
  double sim_time;
  int done;     /* the next step to run (nsteps when every step ran) */
  int pending;  /* 1: step done - 1 ran, its checks are Python's */
  char error[512];  /* MuJoCo's fatal error, when the call returns 1 */
} StepLoop;

/* MuJoCo's fatal errors (mju_error) come back as a return value: the Python bindings' own
 * handler throws a C++ exception, which would have to unwind through this C frame and ctypes. */
static jmp_buf error_jump;
static char error_message[512];

static void trap_error(const char* msg) {
  strncpy(error_message, msg, sizeof(error_message) - 1);
  error_message[sizeof(error_message) - 1] = 0;
  longjmp(error_jump, 1);
}

static int geom_index(int g, int ngeom) {
  return g < 0 ? g + ngeom : g;  /* a Python list read at -1 (a flex contact) is its last entry */
}

static void drive_step(const mjModel* m, const mjData* d, StepLoop* s) {
  if (s->opening) {
    double v = s->open_half0 + s->close_speed * (d->time - s->open_t0);
    double outer = v < s->half_max ? v : s->half_max;            /* min(half_max, v) */
    for (int k = 0; k < s->n_fingers; k++) {
      m->jnt_range[2 * s->finger_jnt[k]] = 0.0;
      m->jnt_range[2 * s->finger_jnt[k] + 1] = outer;
    }
    s->opening = outer < s->half_max;
    return;
  }
  if (!s->closing) return;
  double x = s->close_half0 - s->close_speed * (d->time - s->close_t0);
  double inner = x > 0.0 ? x : 0.0;                             /* max(0.0, x) */
  for (int k = 0; k < s->n_fingers; k++) {
    mjtNum* rng = m->jnt_range + 2 * s->finger_jnt[k];
    double q = d->qpos[s->finger_qadr[k]];
    double held = (0.0 > q ? 0.0 : q) + s->backlash;            /* max(q, 0.0) + backlash */
    double outer = held < rng[1] ? held : rng[1];                /* min(rng[1], held) */
    double w = outer - s->slack;
    rng[0] = w < inner ? w : inner;                              /* min(inner, w) */
    rng[1] = outer;
  }
}

/* TrialState.robot_object_depth and the guard's first test: 1 when the deepest robot-object
 * contact is deeper than allowed. Exact: a minimum and a negation, as in Python. */
static int guard_depth_fails(const mjModel* m, const mjData* d, const StepLoop* s) {
  int found = 0;
  double deepest = 0.0;
  for (int i = 0; i < d->ncon; i++) {
    int a = geom_index(d->contact[i].geom[0], m->ngeom), b = geom_index(d->contact[i].geom[1], m->ngeom);
    if ((s->is_obj[a] && s->is_robot[b]) || (s->is_obj[b] && s->is_robot[a])) {
      double dist = d->contact[i].dist;
      if (!found || dist < deepest) deepest = dist;
      found = 1;
    }
  }
  double depth = found ? -deepest : 0.0;
  return depth > s->interference;
}

/* TrialState.robot_contact_force's total against the force limit. numpy sums in another order,
 * so this asks Python whenever the total comes within the sum's rounding bound of the limit. */
static int guard_force_may_fail(const mjModel* m, const mjData* d, const StepLoop* s) {
  double total = 0.0, size = 0.0;
  int any = 0;
  for (int i = 0; i < d->ncon; i++) {
    int a = geom_index(d->contact[i].geom[0], m->ngeom), b = geom_index(d->contact[i].geom[1], m->ngeom);
    if (s->is_robot[a] != s->is_robot[b]) {
      int adr = d->contact[i].efc_address;
      double f = adr >= 0 ? d->efc_force[adr] : 0.0;
      total += f;
      size += f < 0 ? -f : f;
      any = 1;
    }
  }
  if (!any) return 0.0 > s->force_limit;
  return total + 1e-9 * size > s->force_limit;
}

/* TrialState.contacts(): the contact bits of the focused objects against everything else. */
static int contact_bits(const mjModel* m, const mjData* d, const StepLoop* s) {
  int bits = 0;
  for (int i = 0; i < d->ncon; i++) {
    int a = geom_index(d->contact[i].geom[0], m->ngeom), b = geom_index(d->contact[i].geom[1], m->ngeom);
    if (s->is_obj[a] != s->is_obj[b]) bits |= s->is_obj[a] ? s->bits_of[b] : s->bits_of[a];
  }
  return bits;
}

/* HoldingWatch's step: applies it and returns 0, or returns 1 (and changes nothing) when the
 * object would be lost at this step. */
static int holding_step(const mjData* d, StepLoop* s, int bits) {
  int ml = (bits & 1) ? 0 : s->missing_l + 1;
  if (ml > s->grace) return 1;
  int mr = (bits & 2) ? 0 : s->missing_r + 1;
  if (mr > s->grace) return 1;
  int table = (bits & 4) != 0;
  if (bits & 8) return 1;
  if (table && s->clear) return 1;
  s->missing_l = ml;
  s->missing_r = mr;
  if (!s->clear && !table && d->xipos[3 * s->obj_body + 2] - s->z0 > s->clear_height) s->clear = 1;
  return 0;
}

/* The first-touch hook: 1 when the robot touches a geom that ends the watch. */
static int first_touch(const mjModel* m, const mjData* d, const StepLoop* s) {
  for (int i = 0; i < d->ncon; i++) {
    int a = geom_index(d->contact[i].geom[0], m->ngeom), b = geom_index(d->contact[i].geom[1], m->ngeom);
    if (s->is_robot[a] != s->is_robot[b] && s->touch_target[s->is_robot[a] ? b : a]) return 1;
  }
  return 0;
}

static void run_steps(const mjModel* m, mjData* d, StepLoop* s) {
  const double* found = d->sensordata + s->found_adr;
  const double* dist = d->sensordata + s->dist_adr;
  for (int i = s->start; i < s->nsteps; i++) {
    const double* goal = s->goals + (long)i * s->n_arm;
    for (int k = 0; k < s->n_arm; k++) d->ctrl[s->arm[k]] = goal[k];
    mj_step(m, d);
    if (s->closing || s->opening) {
      drive_step(m, d, s);
      if (s->closing) {  /* max(peak, left, right) */
        double l = d->sensordata[s->pad_l], r = d->sensordata[s->pad_r];
        if (l > s->peak) s->peak = l;
        if (r > s->peak) s->peak = r;
      }
    }
    s->sim_time += s->dt;
    /* The checks, in the Python loop's order: penetration, the hook, the watch. */
    int python = 0, new_pen = *found != 0.0 && -*dist > s->max_pen;
    if (new_pen && -*dist > s->max_penetration) python = 1;
    if (!python && s->touch_target && first_touch(m, d, s)) python = 1;
    if (!python && s->watch == WATCH_GUARD)
      python = guard_depth_fails(m, d, s) || guard_force_may_fail(m, d, s);
    int bits = 0;
    if (!python && s->watch == WATCH_HOLDING) {
      bits = d->ncon ? contact_bits(m, d, s) : 0;
      python = holding_step(d, s, bits);
    }
    if (python) {
      s->done = i + 1;
      s->pending = 1;
      return;
    }
    if (new_pen) s->max_pen = -*dist;
  }
  s->done = s->nsteps;
  s->pending = 0;
}

/* 0, or 1 with s->error set when MuJoCo raised a fatal error (the step it happened in is lost,
 * as it is when the Python binding raises). */
int gb_run_steps(const mjModel* m, mjData* d, StepLoop* s) {
  void (*volatile previous)(const char*) = mju_user_error;
  if (setjmp(error_jump)) {
    mju_user_error = previous;
    memcpy(s->error, error_message, sizeof(s->error));
    return 1;
  }
  mju_user_error = trap_error;
  run_steps(m, d, s);
  mju_user_error = previous;
  return 0;
}

/* make perf's physics limit (bench.measure.perf.replay): a recorded segment's mj_step calls and
 * nothing else. Call c writes its controls, sets the joint ranges when they changed
 * (range_of[c] >= 0: row range_of[c] of `ranges`), then steps nsteps[c] times. */
void gb_replay(const mjModel* m, mjData* d, int ncalls, const double* ctrls, const int* range_of,
               const double* ranges, const int* nsteps) {
  for (int c = 0; c < ncalls; c++) {
    memcpy(d->ctrl, ctrls + (long)c * m->nu, sizeof(mjtNum) * m->nu);
    if (range_of[c] >= 0) memcpy(m->jnt_range, ranges + (long)range_of[c] * 2 * m->njnt, sizeof(mjtNum) * 2 * m->njnt);
    for (int k = 0; k < nsteps[c]; k++) mj_step(m, d);
  }
}
