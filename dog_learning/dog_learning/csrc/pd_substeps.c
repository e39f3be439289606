/* The env's physics steps of one decision period in C: the executor's PD law, then mj_step, per physics step.
 *
 * Loaded with ctypes by dog_learning/substeps.py, which checks its results against joint_executor.pd and
 * sim_bridge.physics bit for bit. Each operation is the one numpy performs, in the same order; built with
 * -ffp-contract=off so that no multiply-add is fused. ctypes releases the GIL around the call.
 */

typedef void (*mj_step_fn)(const void *model, void *data);

/* Step n times; return the index of the step after which MuJoCo counted a bad state (it then reset the state), or -1. */
int pd_substeps(int n, mj_step_fn mj_step, const void *model, void *data, int num_joints,
                const double *targets, const double *q, const double *qd, double *ctrl,
                const double *kp, const double *kd, const double *limit,
                const int *bad_qpos, const int *bad_qvel, const int *bad_qacc, int bad_count)
{
  for (int k = 0; k < n; k++) {
    for (int j = 0; j < num_joints; j++) {
      double effort = (targets[j] - q[j]) * kp[j];
      effort = effort - kd[j] * qd[j];
      double low = -limit[j];
      /* np.maximum and np.minimum: a NaN goes through */
      effort = (effort >= low || effort != effort) ? effort : low;
      effort = (effort <= limit[j] || effort != effort) ? effort : limit[j];
      ctrl[j] = effort;
    }
    mj_step(model, data);
    if (*bad_qpos + *bad_qvel + *bad_qacc != bad_count)
      return k;
  }
  return -1;
}
