# Bundled parameters of the three Bionic Dog nodes (any namespace, /dog by default), used by run_dog.sh and `make demo`.
# Only what differs from the defaults is listed; every parameter, with its default, is in the README's parameter tables.
/**/sim_bridge:
  ros__parameters:
    mode: realtime            # run_dog.sh --lockstep switches sim and executor to lockstep

/**/joint_executor:
  ros__parameters:
    mode: realtime
