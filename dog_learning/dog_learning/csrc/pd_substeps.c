/* The env's physics steps of one decision period in C: the executor's PD law, then mj_step, per physics step.
 *
 * Loaded with ctypes by dog_learning/substeps.py, which checks its results against joint_executor.pd and
 * sim_bridge.physics bit for bit. Each operation is the one numpy performs, in the same order; built with
 * -ffp-contract=off so that no multiply-add is fused. ctypes releases the GIL around the call.
 */

typedef void (*mj_step_fn)(const void *model, void *data);

/* What stays the same between calls; substeps.py fills it in once (the gains again when they change). */
typedef struct {
  mj_step_fn mj_step;
  const void *model;
  void *data;
  int num_joints;
  const double *targets, *q, *qd;
  double *ctrl;
  const double *kp, *kd, *limit;
  const int *bad_qpos, *bad_qvel, *bad_qacc; /* MuJoCo's warning counters */
} pd_substeps_args;

/* Step n times; return the index of the step after which MuJoCo counted a bad state (it then reset the state), or -1. */
int pd_substeps(int n, const pd_substeps_args *a)
{
  const int bad_count = *a->bad_qpos + *a->bad_qvel + *a->bad_qacc;
  for (int k = 0; k < n; k++) {
    for (int j = 0; j < a->num_joints; j++) {
      double effort = (a->targets[j] - a->q[j]) * a->kp[j];
      effort = effort - a->kd[j] * a->qd[j];
      double low = -a->limit[j];
      /* np.maximum and np.minimum: a NaN goes through */
      effort = (effort >= low || effort != effort) ? effort : low;
      effort = (effort <= a->limit[j] || effort != effort) ? effort : a->limit[j];
      a->ctrl[j] = effort;
    }
    a->mj_step(a->model, a->data);
    if (*a->bad_qpos + *a->bad_qvel + *a->bad_qacc != bad_count)
      return k;
  }
  return -1;
}
