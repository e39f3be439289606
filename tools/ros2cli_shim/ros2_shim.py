"""A small stand-in for the ROS 2 ``ros2`` command line (topic list/echo/hz/info/pub/type, node list, param list/get/set)."""

import argparse
import array
import copy
import importlib
import math
import os
import signal
import sys
import time

SUPPORTED = 'ros2 topic {list,echo,hz,info,pub,type}, ros2 node list, ros2 param {list,get,set}'
TOPIC_VERBS = ('list', 'echo', 'hz', 'info', 'pub', 'type')
NODE_VERBS = ('list',)
PARAM_VERBS = ('list', 'get', 'set')
SERVICE_WAIT_S = 5.0
DEFAULT_TRUNCATE_LENGTH = 128
DEFAULT_WINDOW_SIZE = 10000
DEFAULT_SPIN_TIME = 1.0
TOPIC_WAIT_S = 3.0
TYPE_WAIT_S = 5.0
SETTLE_FIRST_S = 0.3
SETTLE_STEP_S = 0.1
SETTLE_QUIET_S = 0.8
SETTLE_LONGEST_S = 6.0
ACK_WAIT_S = 2.0
NAMES_WAIT_S = 2.0
PUBLISHER_WAIT_S = 0.5
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'


_STOP = {'signal': None}


class CommandError(Exception):
    """An error reported as one line on stderr with exit status 1."""


def positive_float(text):
    """Parse a float greater than zero."""
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError('value must be positive')
    return value


def nonnegative_float(text):
    """Parse a float of zero or more."""
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError('value must be non-negative')
    return value


def positive_int(text):
    """Parse an integer greater than zero."""
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError('value must be a positive integer')
    return value


def nonnegative_int(text):
    """Parse an integer of zero or more."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError('value must be a non-negative integer')
    return value


def split_type(type_str):
    """Split 'pkg/msg/Name' or 'pkg/Name' into (pkg, 'msg', Name)."""
    parts = type_str.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise CommandError(f"The passed message type '{type_str}' is invalid")
    return parts


def full_type_name(type_str):
    """Return the 'pkg/msg/Name' spelling of a type string."""
    return '/'.join(split_type(type_str))


def get_message_class(type_str):
    """Import and return the message class named by a type string."""
    pkg, sub, name = split_type(type_str)
    try:
        module = importlib.import_module(f'{pkg}.{sub}')
        cls = getattr(module, name)
    except (ImportError, AttributeError):
        raise CommandError(f"The passed message type '{type_str}' is invalid") from None
    if not hasattr(cls, 'get_fields_and_field_types'):
        raise CommandError(f"The passed message type '{type_str}' is invalid")
    return cls


def is_message(value):
    """Tell whether a value is a ROS message instance."""
    return hasattr(value, 'get_fields_and_field_types')


def nested_type(field_type):
    """Split a field type string into (kind, element type, bound) for arrays and sequences."""
    if field_type.startswith('sequence<') and field_type.endswith('>'):
        inner = field_type[len('sequence<'):-1]
        if ',' in inner:
            elem, bound = inner.rsplit(',', 1)
            return 'bounded', elem.strip(), bound.strip()
        return 'sequence', inner, None
    if field_type.endswith(']') and '[' in field_type:
        elem, size = field_type[:-1].rsplit('[', 1)
        return 'array', elem, size
    return None, field_type, None


def _elem_name(elem):
    """Spell an element type like rosidl_runtime_py does."""
    if '/' in elem:
        return full_type_name(elem)
    return elem


def abbreviate_array(value, field_type):
    """Describe an array field instead of printing it (--no-arr)."""
    kind, elem, bound = nested_type(field_type)
    elem = _elem_name(elem)
    if kind == 'array':
        return f'<array type: {elem}[{bound}]>'
    if kind == 'bounded':
        return f'<sequence type: {elem}[{bound}], length: {len(value)}>'
    return f'<sequence type: {elem}, length: {len(value)}>'


def convert_value(value, field_type=None, truncate_length=None, no_arr=False, no_str=False):
    """Convert a field value into plain Python data for YAML."""
    import numpy

    if isinstance(value, bytes):
        if truncate_length is not None and len(value) > truncate_length:
            return ''.join(chr(c) for c in value[:truncate_length]) + '...'
        return ''.join(chr(c) for c in value)
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        if no_arr and field_type is not None:
            return abbreviate_array(value, field_type)
        items = list(value)
        extra = []
        if truncate_length is not None and len(items) > truncate_length:
            items = items[:truncate_length]
            extra = ['...']
        items = [convert_value(v, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
                 for v in items] + extra
        return tuple(items) if isinstance(value, tuple) else items
    if isinstance(value, numpy.generic):
        return value.item()
    if isinstance(value, (bool, int, float)):
        return value
    if is_message(value):
        return message_to_dict(value, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    return value


def message_to_dict(msg, truncate_length=None, no_arr=False, no_str=False):
    """Convert a message into an ordered dict of plain values."""
    out = {}
    for name, field_type in msg.get_fields_and_field_types().items():
        out[name] = convert_value(getattr(msg, name), field_type, truncate_length, no_arr, no_str)
    return out


def message_to_yaml(msg, truncate_length=None, no_arr=False, no_str=False, flow_style=False):
    """Render a message as YAML the way ros2cli does."""
    import yaml

    data = message_to_dict(msg, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    return yaml.dump(data, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style, sort_keys=False)


def set_message_fields(msg, values, stamp_setters):
    """Fill a message from a dict, recursively; 'auto' headers and 'now' times go to stamp_setters."""
    import numpy

    if not isinstance(values, dict):
        raise TypeError(f'Value {values!r} for a {type(msg).__name__} is not a dictionary')
    fields = msg.get_fields_and_field_types()
    for name, raw in values.items():
        if name not in fields:
            raise AttributeError(f"'{type(msg).__name__}' has no field '{name}'")
        current = getattr(msg, name)
        field_type = fields[name]
        kind, elem, _ = nested_type(field_type)
        if is_message(current):
            qualified = f'{type(current).__module__}.{type(current).__name__}'
            value = type(current)()
            if qualified == 'std_msgs.msg._header.Header' and raw == 'auto':
                stamp_setters.append(lambda t, v=value: setattr(v, 'stamp', t))
            elif qualified == 'builtin_interfaces.msg._time.Time' and raw == 'now':
                stamp_setters.append(lambda t, m=msg, n=name: setattr(m, n, t))
            else:
                set_message_fields(value, raw, stamp_setters)
        elif kind is not None and '/' in elem:
            cls = get_message_class(elem)
            value = []
            for item in raw:
                sub = cls()
                set_message_fields(sub, item, stamp_setters)
                value.append(sub)
        elif isinstance(current, array.array):
            value = array.array(current.typecode, raw)
        elif isinstance(current, numpy.ndarray):
            value = numpy.array(raw, dtype=current.dtype)
        elif isinstance(current, bytes) and isinstance(raw, int):
            value = bytes([raw])
        elif isinstance(current, (list, tuple)):
            value = list(raw)
        else:
            value = type(current)(raw)
        setattr(msg, name, value)


def is_hidden_name(name):
    """Tell whether a topic or node name has a hidden token (one starting with '_')."""
    return any(token.startswith('_') for token in name.split('/') if token)


class Session:
    """One rclpy context, a hidden node and a SingleThreadedExecutor."""

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.rclpy = rclpy
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(
            f'_ros2cli_shim_{os.getpid()}', start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        return self

    def __exit__(self, *exc):
        try:
            self.executor.shutdown(timeout_sec=0.5)
        except Exception:
            pass
        try:
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown()
        return False

    def ok(self):
        """Tell whether the context is still up."""
        return self.rclpy.ok()

    def spin(self, seconds=None, until=None):
        """Spin until `until()` holds, `seconds` pass or shutdown; raise KeyboardInterrupt after SIGINT/SIGTERM."""
        deadline = None if seconds is None else time.monotonic() + seconds
        while self.ok():
            if _STOP['signal'] is not None:
                raise KeyboardInterrupt
            if until is not None and until():
                return True
            step = 0.1
            if deadline is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                step = min(step, left)
            self.executor.spin_once(timeout_sec=step)
        return bool(until is not None and until())

    def topics(self, include_hidden=False):
        """Return sorted (name, [types]) pairs from the graph."""
        pairs = self.node.get_topic_names_and_types()
        if not include_hidden:
            pairs = [(n, t) for n, t in pairs if not is_hidden_name(n)]
        return sorted(pairs)

    def topic_types(self, topic):
        """Return the types the graph knows for a topic, or None."""
        for name, types in self.node.get_topic_names_and_types():
            if name == topic:
                return types
        return None

    def wait_for_type(self, topic, seconds):
        """Wait up to `seconds` (None: forever) for a topic to appear and return its message class."""
        found = {}

        def known():
            types = self.topic_types(topic)
            if types:
                found['types'] = types
            return bool(types)

        if not self.spin(seconds, until=known):
            return None
        types = found['types']
        if len(types) > 1:
            raise CommandError(
                f"Cannot use topic '{topic}', as it contains more than one type: [{', '.join(types)}]")
        return get_message_class(types[0])


def qos_from_args(args, base):
    """Apply --qos-* overrides to a QoS profile."""
    from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy

    if getattr(args, 'qos_reliability', None):
        base.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if getattr(args, 'qos_durability', None):
        base.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if getattr(args, 'qos_depth', None):
        base.depth = args.qos_depth
    return base


def choose_subscription_qos(node, topic, args):
    """Pick a QoS that matches every known publisher of a topic, as ros2cli does."""
    from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy, qos_profile_sensor_data

    qos = copy.copy(qos_profile_sensor_data)
    infos = node.get_publishers_info_by_topic(topic)
    if infos:
        if all(i.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for i in infos):
            qos.reliability = QoSReliabilityPolicy.RELIABLE
        else:
            qos.reliability = QoSReliabilityPolicy.BEST_EFFORT
        if all(i.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            qos.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
        else:
            qos.durability = QoSDurabilityPolicy.VOLATILE
    return qos_from_args(args, qos)


def out(text='', end='\n'):
    """Print to stdout and flush, so pipes see each line at once."""
    sys.stdout.write(text + end)
    sys.stdout.flush()


def graph_snapshot(s):
    """Everything discovery has told this node so far: nodes, each node's endpoints, topics and endpoint counts."""
    node = s.node
    own = node.get_fully_qualified_name()
    nodes = sorted((ns, name) for name, ns in node.get_node_names_and_namespaces()
                   if ns.rstrip('/') + '/' + name != own)
    endpoints = []
    for ns, name in nodes:
        try:
            pubs = node.get_publisher_names_and_types_by_node(name, ns)
            subs = node.get_subscriber_names_and_types_by_node(name, ns)
        except Exception:
            pubs = subs = None
        endpoints.append((ns, name, tuple(sorted((t, tuple(ty)) for t, ty in pubs or ())),
                          tuple(sorted((t, tuple(ty)) for t, ty in subs or ())), pubs is not None))
    topics = tuple(sorted((t, tuple(ty)) for t, ty in node.get_topic_names_and_types()))
    counts = []
    unknown = False
    for topic, _ in topics:
        infos = node.get_publishers_info_by_topic(topic) + node.get_subscriptions_info_by_topic(topic)
        unknown = unknown or any(i.node_name == UNKNOWN_NODE_NAME for i in infos)
        counts.append((topic, node.count_publishers(topic), node.count_subscribers(topic)))
    return {'nodes': tuple(nodes), 'endpoints': tuple(endpoints), 'topics': topics, 'counts': tuple(counts),
            'unknown': unknown}


def graph_complete(snapshot):
    """Whether every discovered node's endpoints, and every endpoint's node, are known (each node has /rosout)."""
    if snapshot['unknown']:
        return False
    for _ns, _name, pubs, _subs, ok in snapshot['endpoints']:
        if not ok or not any(t == '/rosout' for t, _ in pubs):
            return False
    return True


def spin_until_graph_settles(s, spin_time, include_hidden, quiet_s=SETTLE_QUIET_S, longest_s=SETTLE_LONGEST_S):
    """Topics after discovery: spin until the graph is complete and unchanged for `quiet_s` (at most `longest_s`).

    Without a daemon each command discovers the graph anew. A running participant announces itself only
    periodically (every 0.5 s with the nodes' Fast DDS profile, 3 s by default), so a command waits until what it
    has seen is complete (every node with its endpoints) and has stayed the same for longer than that period.
    """
    start = time.monotonic()
    deadline = start + max(longest_s, spin_time)
    s.spin(min(spin_time, SETTLE_FIRST_S))
    snap = graph_snapshot(s)
    stable_since = time.monotonic()
    while time.monotonic() < deadline:
        s.spin(SETTLE_STEP_S)
        now = graph_snapshot(s)
        t = time.monotonic()
        if now != snap:
            snap, stable_since = now, t
            continue
        quiet = quiet_s if snap['nodes'] else max(quiet_s, spin_time)
        if t - stable_since >= quiet and graph_complete(snap):
            break
    return s.topics(include_hidden=include_hidden)


def cmd_topic_list(args):
    """Print the topics in the graph."""
    with Session() as s:
        pairs = spin_until_graph_settles(s, args.spin_time, args.include_hidden_topics)
        if args.count_topics:
            out(str(len(pairs)))
            return 0
        if args.verbose:
            for is_pub in (True, False):
                lines = ['Published topics:' if is_pub else 'Subscribed topics:']
                for name, types in pairs:
                    count = s.node.count_publishers(name) if is_pub else s.node.count_subscribers(name)
                    if count:
                        word = 'publisher' if is_pub else 'subscriber'
                        plural = 's' if count > 1 else ''
                        lines.append(f' * {name} [{", ".join(types)}] {count} {word}{plural}')
                out('\n'.join(lines) + '\n')
            return 0
        for name, types in pairs:
            out(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


def wait_for_topic(s, topic, seconds):
    """Spin until the graph settles and the topic appears (at most `seconds` more), then until its nodes are known."""
    spin_until_graph_settles(s, 0.0, True)
    if s.spin(seconds, until=lambda: bool(s.topic_types(topic))):

        def names_known():
            infos = s.node.get_publishers_info_by_topic(topic) + s.node.get_subscriptions_info_by_topic(topic)
            return all(i.node_name != UNKNOWN_NODE_NAME for i in infos)

        s.spin(NAMES_WAIT_S, until=names_known)
    return s.topic_types(topic)


def cmd_topic_type(args):
    """Print the type of a topic."""
    with Session() as s:
        types = wait_for_topic(s, args.topic_name, args.spin_time)
        if not types:
            raise CommandError(f"Unknown topic '{args.topic_name}'")
        for t in types:
            out(t)
    return 0


def cmd_topic_info(args):
    """Print the type and endpoint counts of a topic."""
    with Session() as s:
        types = wait_for_topic(s, args.topic_name, args.spin_time)
        if not types:
            raise CommandError(f"Unknown topic '{args.topic_name}'")
        end = '\n\n' if args.verbose else '\n'
        type_str = types[0] if len(types) == 1 else types
        out(f'Type: {type_str}', end=end)
        out(f'Publisher count: {s.node.count_publishers(args.topic_name)}', end=end)
        if args.verbose:
            for info in s.node.get_publishers_info_by_topic(args.topic_name):
                out(str(info), end=end)
        out(f'Subscription count: {s.node.count_subscribers(args.topic_name)}', end=end)
        if args.verbose:
            for info in s.node.get_subscriptions_info_by_topic(args.topic_name):
                out(str(info), end=end)
    return 0


def cmd_topic_echo(args):
    """Print messages from a topic as YAML."""
    fields = None
    if args.field is not None:
        fields = [f for f in args.field.split('.') if f]
        if not fields:
            raise CommandError(f"Invalid field value '{args.field}'")
    truncate = None if args.full_length else args.truncate_length
    msg_class = get_message_class(args.message_type) if args.message_type else None

    with Session() as s:
        start = time.monotonic()
        if msg_class is None:
            wait = args.timeout if args.timeout is not None else TYPE_WAIT_S
            msg_class = s.wait_for_type(args.topic_name, wait)
            if msg_class is None:
                if not s.ok():
                    return 0
                raise CommandError(f"Could not determine the type for the passed topic '{args.topic_name}'")
        else:
            s.spin(PUBLISHER_WAIT_S, until=lambda: s.node.get_publishers_info_by_topic(args.topic_name))
        qos = choose_subscription_qos(s.node, args.topic_name, args)
        state = {'done': False}

        def callback(msg):
            if state['done']:
                return
            sub = msg
            for f in fields or ():
                try:
                    sub = getattr(sub, f)
                except AttributeError as ex:
                    raise CommandError(f"Invalid field '{'.'.join(fields)}': {ex}") from None
            if args.once:
                state['done'] = True
            if is_message(sub):
                out(message_to_yaml(sub, truncate, args.no_arr, args.no_str, args.flow_style), end='---\n')
            else:
                out(str(sub), end='\n---\n')

        s.node.create_subscription(msg_class, args.topic_name, callback, qos)
        left = None if args.timeout is None else max(0.0, args.timeout - (time.monotonic() - start))
        s.spin(left, until=lambda: state['done'])
    return 0


class RateMeter:
    """Inter-arrival statistics over a sliding window, printed as ros2cli's `topic hz` does."""

    def __init__(self, window_size, clock):
        self.window_size = window_size
        self.clock = clock
        self.msg_t0 = -1
        self.msg_tn = 0
        self.last_printed_tn = 0
        self.times = []

    def tick(self, _msg=None):
        """Record one message arrival."""
        curr = self.clock()
        if self.msg_t0 < 0 or self.msg_t0 > curr:
            self.msg_t0 = curr
            self.msg_tn = curr
            self.times = []
        else:
            self.times.append(curr - self.msg_tn)
            self.msg_tn = curr
        if len(self.times) > self.window_size:
            self.times.pop(0)

    def get_hz(self):
        """Return (rate, min, max, std dev, n) in ns units once a second of new messages has passed."""
        if not self.times:
            return None
        if self.last_printed_tn == 0:
            self.last_printed_tn = self.msg_tn
            return None
        if self.msg_tn < self.last_printed_tn + 1e9:
            return None
        n = len(self.times)
        mean = sum(self.times) / n
        rate = 1.0 / mean if mean > 0.0 else 0.0
        std_dev = math.sqrt(sum((x - mean) ** 2 for x in self.times) / n)
        self.last_printed_tn = self.msg_tn
        return rate, min(self.times), max(self.times), std_dev, n

    def format(self):
        """Return the report lines, or None when there is nothing new to report."""
        ret = self.get_hz()
        if ret is None:
            return None
        rate, lo, hi, std, n = ret
        return ('average rate: %.3f\n\tmin: %.3fs max: %.3fs std dev: %.5fs window: %s'
                % (rate * 1e9, lo * 1e-9, hi * 1e-9, std * 1e-9, n))


def cmd_topic_hz(args):
    """Print the receive rate of a topic every second."""
    from rclpy.qos import qos_profile_sensor_data

    with Session() as s:
        start = time.monotonic()

        def left():
            if args.duration is None:
                return None
            return max(0.0, args.duration - (time.monotonic() - start))

        msg_class = s.wait_for_type(args.topic_name, 1.0)
        if msg_class is None and s.ok() and (left() is None or left() > 0):
            out(f'WARNING: topic [{args.topic_name}] does not appear to be published yet')
            msg_class = s.wait_for_type(args.topic_name, left())
        if msg_class is None:
            return 0
        if args.use_wtime:
            clock = time.time_ns
        else:
            ros_clock = s.node.get_clock()

            def clock():
                return ros_clock.now().nanoseconds
        meter = RateMeter(args.window_size, clock)
        s.node.create_subscription(msg_class, args.topic_name, meter.tick,
                                   qos_from_args(args, copy.copy(qos_profile_sensor_data)), raw=True)

        def report():
            text = meter.format()
            if text is not None:
                out(text)
            return False

        s.spin(left(), until=report)
    return 0


def cmd_topic_pub(args):
    """Publish a message built from YAML, once, a number of times, or at a rate."""
    import yaml
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    if args.once and args.times:
        raise CommandError('Cannot pass both -1 and -t <times>')
    msg_class = get_message_class(args.message_type)
    try:
        values = yaml.safe_load(args.values) if args.values.strip() else {}
    except yaml.YAMLError as ex:
        raise CommandError(f'The passed value is not valid YAML: {ex}') from None
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise CommandError('The passed value needs to be a dictionary in YAML format')
    msg = msg_class()
    stamp_setters = []
    try:
        set_message_fields(msg, values, stamp_setters)
    except Exception as ex:
        raise CommandError(f'Failed to populate field: {ex}') from None
    times = 1 if args.once else args.times
    wait_for = args.wait_matching_subscriptions
    if wait_for is None:
        wait_for = 1 if times else 0

    with Session() as s:
        qos = qos_from_args(args, QoSProfile(depth=10))
        pub = s.node.create_publisher(msg_class, args.topic_name, qos)
        if wait_for > 0:
            out(f'Waiting for at least {wait_for} matching subscription(s)...')
            matched = s.spin(args.max_wait_time_secs,
                             until=lambda: pub.get_subscription_count() >= wait_for)
            if not s.ok():
                return 0
            if not matched:
                sys.stderr.write(
                    f'WARNING: only {pub.get_subscription_count()} of {wait_for} matching '
                    f'subscription(s) after {args.max_wait_time_secs:g} s; publishing anyway\n')
        out('publisher: beginning loop')
        count = {'n': 0}

        def publish():
            if stamp_setters:
                now = s.node.get_clock().now().to_msg()
                for setter in stamp_setters:
                    setter(now)
            count['n'] += 1
            if args.print and count['n'] % args.print == 0:
                out('publishing #%d: %r\n' % (count['n'], msg))
            pub.publish(msg)

        publish()
        if times != 1:
            s.node.create_timer(1.0 / args.rate, publish)
            s.spin(until=lambda: times and count['n'] >= times)
        no_wait = Duration(seconds=0)
        s.spin(ACK_WAIT_S, until=lambda: pub.wait_for_all_acked(no_wait))
        if s.ok():
            time.sleep(args.keep_alive)
    return 0


def cmd_node_list(args):
    """Print the nodes in the graph."""
    with Session() as s:
        spin_until_graph_settles(s, args.spin_time, True)
        names = []
        for name, ns in s.node.get_node_names_and_namespaces():
            full = ns.rstrip('/') + '/' + name
            if args.all or not is_hidden_name(full):
                names.append(full)
        if args.count_nodes:
            out(str(len(names)))
        else:
            for full in sorted(names):
                out(full)
    return 0


def parameter_value_from_text(text):
    """A ParameterValue from the YAML text of `ros2 param set` (bool, integer, double, string or arrays of them)."""
    import yaml
    from rcl_interfaces.msg import ParameterType, ParameterValue

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, list) and value and all(isinstance(v, bool) for v in value):
        pv.type, pv.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, value
    elif isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        pv.type, pv.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, value
    elif isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(v) for v in value]
    elif isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, value
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, text if value is None else str(value)
    return pv


def describe_parameter_value(pv):
    """`ros2 param get` output of a ParameterValue."""
    from rcl_interfaces.msg import ParameterType as T

    kinds = {T.PARAMETER_BOOL: ('Boolean value is', 'bool_value'), T.PARAMETER_INTEGER: ('Integer value is', 'integer_value'),
             T.PARAMETER_DOUBLE: ('Double value is', 'double_value'), T.PARAMETER_STRING: ('String value is', 'string_value'),
             T.PARAMETER_BYTE_ARRAY: ('Byte values are', 'byte_array_value'),
             T.PARAMETER_BOOL_ARRAY: ('Boolean values are', 'bool_array_value'),
             T.PARAMETER_INTEGER_ARRAY: ('Integer values are', 'integer_array_value'),
             T.PARAMETER_DOUBLE_ARRAY: ('Double values are', 'double_array_value'),
             T.PARAMETER_STRING_ARRAY: ('String values are', 'string_array_value')}
    if pv.type not in kinds:
        return 'Parameter not set.'
    label, attr = kinds[pv.type]
    return f'{label}: {getattr(pv, attr)}'


def call_parameter_service(s, node_name, service, request):
    """Call `<node_name>/<service>` (an rcl_interfaces service) and return its response."""
    import rcl_interfaces.srv as srv

    node_name = node_name if node_name.startswith('/') else '/' + node_name
    kind = {'list_parameters': srv.ListParameters, 'get_parameters': srv.GetParameters,
            'set_parameters': srv.SetParameters}[service]
    client = s.node.create_client(kind, f'{node_name}/{service}')
    if not s.spin(SERVICE_WAIT_S, until=client.service_is_ready):
        raise CommandError(f'Node not found: {node_name}')
    future = client.call_async(request(kind))
    if not s.spin(SERVICE_WAIT_S, until=future.done) or future.result() is None:
        raise CommandError(f'No answer from {node_name}/{service}')
    return future.result()


def cmd_param_list(args):
    """List the parameters of a node (or of every node)."""
    with Session() as s:
        if args.node_name:
            names = [args.node_name if args.node_name.startswith('/') else '/' + args.node_name]
        else:
            spin_until_graph_settles(s, args.spin_time, True)
            names = sorted(ns.rstrip('/') + '/' + n for n, ns in s.node.get_node_names_and_namespaces()
                           if not is_hidden_name(ns.rstrip('/') + '/' + n))
        for name in names:
            result = call_parameter_service(s, name, 'list_parameters', lambda k: k.Request())
            out(f'{name}:')
            for p in sorted(result.result.names):
                out(f'  {p}')
    return 0


def cmd_param_get(args):
    """Print the value of one parameter of a node."""
    with Session() as s:
        result = call_parameter_service(s, args.node_name, 'get_parameters',
                                        lambda k: k.Request(names=[args.parameter_name]))
        if not result.values:
            raise CommandError('Parameter not set')
        out(describe_parameter_value(result.values[0]))
    return 0


def cmd_param_set(args):
    """Set one parameter of a node; exit status 1 when the node refuses it."""
    from rcl_interfaces.msg import Parameter

    with Session() as s:
        param = Parameter(name=args.parameter_name, value=parameter_value_from_text(args.value))
        result = call_parameter_service(s, args.node_name, 'set_parameters', lambda k: k.Request(parameters=[param]))
        res = result.results[0]
        if res.successful:
            out('Set parameter successful' + (f': {res.reason}' if res.reason else ''))
            return 0
        sys.stderr.write('Setting parameter failed' + (f': {res.reason}' if res.reason else '') + '\n')
        return 1


def add_spin_time(parser, default=DEFAULT_SPIN_TIME, what='Spin time in seconds to wait for discovery'):
    """Add --spin-time, the discovery wait of a node without a daemon."""
    parser.add_argument(
        '--spin-time', type=nonnegative_float, default=default,
        help=what + ' (there is no daemon; raise it if entries are missing) (default: %(default)s)')


def add_qos(parser, depth=True):
    """Add the --qos-reliability/--qos-durability/--qos-depth overrides."""
    parser.add_argument('--qos-reliability', choices=['system_default', 'reliable', 'best_effort'],
                        help='Quality of service reliability setting')
    parser.add_argument('--qos-durability', choices=['system_default', 'transient_local', 'volatile'],
                        help='Quality of service durability setting')
    if depth:
        parser.add_argument('--qos-depth', type=positive_int, help='Queue size setting')


def build_parser():
    """Build the argparse tree."""
    root = argparse.ArgumentParser(
        prog='ros2',
        description='A stand-in for the ros2 command line that covers: ' + SUPPORTED + '.',
        epilog="Run 'ros2 <command> -h' for the options of a command.")
    cmds = root.add_subparsers(dest='command', metavar='Commands')

    topic = cmds.add_parser('topic', help='Various topic related sub-commands',
                            description='Various topic related sub-commands')
    verbs = topic.add_subparsers(dest='verb', metavar='Commands')

    p = verbs.add_parser('list', help='Output a list of available topics',
                         description='Output a list of available topics')
    p.add_argument('-t', '--show-types', action='store_true', help='Additionally show the topic type')
    p.add_argument('-c', '--count-topics', action='store_true',
                   help='Only display the number of topics discovered')
    p.add_argument('-a', '--include-hidden-topics', '--all', action='store_true',
                   help='Consider hidden topics as well')
    p.add_argument('-v', '--verbose', action='store_true', help='List full details about each topic')
    add_spin_time(p)
    p.set_defaults(func=cmd_topic_list)

    p = verbs.add_parser('echo', help='Output messages from a topic',
                         description='Output messages from a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument('message_type', nargs='?',
                   help="Type of the ROS message (e.g. 'std_msgs/msg/String'); "
                        'looked up in the graph when left out')
    add_qos(p)
    p.add_argument('--field', help="Echo a selected field of a message; use '.' for sub-fields "
                                   "(e.g. 'header.stamp')")
    p.add_argument('-f', '--full-length', action='store_true',
                   help="Output all elements of arrays, bytes and strings longer than --truncate-length")
    p.add_argument('-l', '--truncate-length', type=nonnegative_int, default=DEFAULT_TRUNCATE_LENGTH,
                   help='The length to truncate arrays, bytes and strings to (default: %(default)s)')
    p.add_argument('--no-arr', action='store_true', help="Don't print array fields of messages")
    p.add_argument('--no-str', action='store_true', help="Don't print string fields of messages")
    p.add_argument('--flow-style', action='store_true', help='Print collections in the flow style')
    p.add_argument('--once', action='store_true', help='Print the first message received and then exit')
    p.add_argument('--timeout', type=positive_float, metavar='SEC',
                   help='Give up after SEC seconds (exit status 0, as ros2cli)')
    p.set_defaults(func=cmd_topic_echo)

    p = verbs.add_parser('hz', help='Print the average receiving rate to screen',
                         description='Print the average receiving rate to screen')
    p.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument('-w', '--window', dest='window_size', type=positive_int, default=DEFAULT_WINDOW_SIZE,
                   metavar='WINDOW',
                   help='Window size, in # of messages, for calculating rate (default: %(default)s)')
    p.add_argument('--wall-time', dest='use_wtime', action='store_true',
                   help='Calculate the rate with wall time')
    p.add_argument('--duration', '--timeout', dest='duration', type=positive_float, metavar='SEC',
                   help='Stop after SEC seconds (an extension; ros2cli runs until Ctrl-C)')
    add_qos(p)
    p.set_defaults(func=cmd_topic_hz)

    p = verbs.add_parser('info', help='Print information about a topic',
                         description='Print information about a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to get info (e.g. '/chatter')")
    p.add_argument('-v', '--verbose', action='store_true',
                   help='Print node names and QoS of the publishers and subscriptions')
    add_spin_time(p, TOPIC_WAIT_S, 'Longest wait in seconds for the topic to be discovered')
    p.set_defaults(func=cmd_topic_info)

    p = verbs.add_parser('type', help='Print a topic\'s type', description='Print a topic\'s type')
    p.add_argument('topic_name', help="Name of the ROS topic (e.g. '/chatter')")
    add_spin_time(p, TOPIC_WAIT_S, 'Longest wait in seconds for the topic to be discovered')
    p.set_defaults(func=cmd_topic_type)

    p = verbs.add_parser('pub', help='Publish a message to a topic',
                         description='Publish a message to a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to publish to (e.g. '/chatter')")
    p.add_argument('message_type', help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    p.add_argument('values', nargs='?', default='{}',
                   help='Values to fill the message with in YAML format (e.g. "{data: 1.5}"); '
                        "'header: auto' and a Time field 'now' take the current time")
    p.add_argument('-r', '--rate', metavar='N', type=positive_float, default=1.0,
                   help='Publishing rate in Hz (default: %(default)s)')
    p.add_argument('-p', '--print', metavar='N', type=nonnegative_int, default=1,
                   help='Only print every N-th published message, 0 for none (default: %(default)s)')
    group = p.add_mutually_exclusive_group()
    group.add_argument('-1', '--once', action='store_true', help='Publish one message and exit')
    group.add_argument('-t', '--times', type=nonnegative_int, default=0,
                       help='Publish this number of times and then exit')
    p.add_argument('-w', '--wait-matching-subscriptions', type=nonnegative_int, default=None,
                   help='Wait for this many matching subscriptions before publishing '
                        '(default: 1 with --once/--times, else 0)')
    p.add_argument('--max-wait-time-secs', type=nonnegative_float, default=5.0,
                   help='Longest wait for matching subscriptions; publish anyway after it '
                        '(default: %(default)s)')
    p.add_argument('--keep-alive', type=nonnegative_float, default=0.1,
                   help='Seconds to keep the publisher up after reliable subscribers acknowledged '
                        'the last message (default: %(default)s)')
    add_qos(p)
    p.set_defaults(func=cmd_topic_pub)

    node = cmds.add_parser('node', help='Various node related sub-commands',
                           description='Various node related sub-commands')
    nverbs = node.add_subparsers(dest='verb', metavar='Commands')
    p = nverbs.add_parser('list', help='Output a list of available nodes',
                          description='Output a list of available nodes')
    p.add_argument('-a', '--all', action='store_true', help='Display all nodes even hidden ones')
    p.add_argument('-c', '--count-nodes', action='store_true',
                   help='Only display the number of nodes discovered')
    add_spin_time(p)
    p.set_defaults(func=cmd_node_list)

    param = cmds.add_parser('param', help='Various param related sub-commands',
                            description='Various param related sub-commands')
    pverbs = param.add_subparsers(dest='verb', metavar='Commands')
    p = pverbs.add_parser('list', help='Output a list of available parameters',
                          description='Output a list of available parameters')
    p.add_argument('node_name', nargs='?', help='Name of the ROS node (all nodes when left out)')
    add_spin_time(p)
    p.set_defaults(func=cmd_param_list)
    p = pverbs.add_parser('get', help='Get parameter', description='Get parameter')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('parameter_name', help='Name of the parameter')
    p.set_defaults(func=cmd_param_get)
    p = pverbs.add_parser('set', help='Set parameter', description='Set parameter')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('parameter_name', help='Name of the parameter')
    p.add_argument('value', help='Value of the parameter (YAML: 1.5, true, [1.0, 2.0], text)')
    p.set_defaults(func=cmd_param_set)
    return root, {'topic': topic, 'node': node, 'param': param}


def _unsupported(argv):
    """Return an error line when argv names a command this stand-in lacks, else None."""
    words = [a for a in argv if not a.startswith('-')]
    if not words:
        return None
    if words[0] not in ('topic', 'node', 'param'):
        return f"ros2: '{words[0]}' is not supported by this stand-in; supported: {SUPPORTED}"
    verbs = {'topic': TOPIC_VERBS, 'node': NODE_VERBS, 'param': PARAM_VERBS}[words[0]]
    if len(words) > 1 and words[1] not in verbs:
        return (f"ros2: '{words[0]} {words[1]}' is not supported by this stand-in; "
                f'supported: {SUPPORTED}')
    return None


def _on_signal(signum, _frame):
    """Note SIGINT/SIGTERM; Session.spin ends the command at its next turn, so teardown stays in order."""
    _STOP['signal'] = signum


def main(argv=None):
    """Run one ros2 command and return its exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    if '-h' not in argv and '--help' not in argv:
        error = _unsupported(argv)
        if error:
            sys.stderr.write(error + '\n')
            return 2
    parser, groups = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if getattr(args, 'verb', None) is None:
        groups[args.command].print_help()
        return 0
    try:
        return args.func(args)
    except CommandError as ex:
        sys.stderr.write(f'{ex}\n')
        return 1
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except Exception as ex:
        if type(ex).__name__ == 'ExternalShutdownException':
            return 0
        raise


if __name__ == '__main__':
    sys.exit(main())
