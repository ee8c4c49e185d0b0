"""Evaluators on another host: two network namespaces joined only by a veth pair stand for two machines.

Namespace "workers" holds the generator and two evaluators, namespace "head" the evolver; each has
its loopback and one end of the veth on a private /24, nothing else (no route out, no other
interface), so no packet can leave them.  Inside them the nodes run with the settings the README
gives for several machines: ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (multicast discovery on the
subnet) and FASTDDS_BUILTIN_TRANSPORTS=UDPv4 (no shared memory, which would let two processes of
one real host skip the network).  The run must complete, its traffic must have crossed the veth
(its byte counters hold at least every goal and result the evolver exchanged, and no node maps a
Fast DDS shared-memory segment), and its bag must hold the same bodies with the same fitness as the
same seed run on one host.
"""

import json
import os
import shutil
import subprocess
import uuid

import pytest

from pgde_core.processes import wait_for

from ros_testing import read_bag_topics, ros2_run, ros_args

# The discovery and transport settings of README "Running across machines".
MULTI_HOST_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
SUBNET = '10.231.7.{}/24'
RUN = dict(method='pgde', budget=8, population_size=4, offspring_per_generation=4, seed=5, train_steps=3000,
           spawn_local=False, report=False, discovery_wait_s=30.0, feedback_timeout_s=30.0)
WAIT_S = 120


def _ip(*args):
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=20)


class TwoHosts:
    """Two network namespaces joined by one veth pair; removed by :meth:`remove` (which deleting the
    namespaces does for the veth too)."""

    def __init__(self):
        tag = uuid.uuid4().hex[:6]
        self.names = {'workers': f'pgde{tag}w', 'head': f'pgde{tag}h'}
        self.links = {'workers': f'pv{tag}w', 'head': f'pv{tag}h'}
        self.made = []

    def create(self):
        for role in ('workers', 'head'):
            self._run('netns', 'add', self.names[role])
            self.made.append(self.names[role])
        self._run('link', 'add', self.links['workers'], 'type', 'veth', 'peer', 'name', self.links['head'])
        for host, (role, ns) in enumerate(self.names.items(), start=1):
            link = self.links[role]
            self._run('link', 'set', link, 'netns', ns)
            self._run('-n', ns, 'addr', 'add', SUBNET.format(host), 'dev', link)
            self._run('-n', ns, 'link', 'set', 'lo', 'up')
            self._run('-n', ns, 'link', 'set', link, 'up')
        return self

    def _run(self, *args):
        done = _ip(*args)
        if done.returncode != 0:
            raise OSError(f'ip {" ".join(args)}: {done.stderr.strip()}')

    def interfaces(self, role):
        return sorted(i['ifname'] for i in json.loads(_ip('-j', '-n', self.names[role], 'link', 'show').stdout))

    def counters(self, role):
        """(bytes sent, bytes received) of the role's end of the veth."""
        stats = json.loads(_ip('-j', '-s', '-n', self.names[role], 'link', 'show', 'dev', self.links[role]).stdout)
        stats = stats[0]['stats64']
        return stats['tx']['bytes'], stats['rx']['bytes']

    def argv(self, role, argv):
        return ['ip', 'netns', 'exec', self.names[role], *argv]

    def remove(self):
        for ns in self.made:
            _ip('netns', 'del', ns)


@pytest.fixture
def two_hosts():
    if shutil.which('ip') is None:
        pytest.skip('iproute2 (ip) is not installed, so no network namespaces can be built')
    hosts = TwoHosts()
    try:
        hosts.create()
    except OSError as exc:  # no CAP_NET_ADMIN / CAP_SYS_ADMIN, or no netns support in this kernel
        hosts.remove()
        pytest.skip(f'cannot build network namespaces here (needs CAP_NET_ADMIN and ip netns): {exc}')
    try:
        yield hosts
    finally:
        hosts.remove()


def start_workers(processes, launch, where, env=None):
    """A generator and two open-loop evaluators; returns once all three serve."""
    nodes = [processes.start(launch(ros2_run('pgde_generator', 'generator')), f'{where}-generator', env)]
    for name in ('worker_a', 'worker_b'):
        nodes.append(processes.start(launch(ros2_run('pgde_evaluator', 'evaluator', '--ros-args', '-r',
                                                     f'__node:={name}', '-p', 'mode:=open_loop')),
                                     f'{where}-{name}', env))
    assert wait_for(lambda: all('serving' in n.output() or not n.alive() for n in nodes), WAIT_S)
    assert all(n.alive() for n in nodes), [n.output()[-2000:] for n in nodes]
    return nodes


def run_evolver(processes, launch, out_dir, name, env=None):
    proc = processes.start(launch(ros2_run('pgde_evolver', 'evolver', *ros_args(
        **RUN, output_dir=str(out_dir), run_id=name))), name, env)
    proc.proc.wait(WAIT_S)
    assert proc.proc.returncode == 0, proc.output()[-3000:]
    return read_bag_topics(out_dir / f'{name}.mcap')


def evaluated(topics):
    """{body id: (voxels, fitness)} of a bag, and the final population with its fitness."""
    bodies = {e.body.id: (bytes(e.body.voxels), e.fitness) for e in topics['/pgde/evaluations']}
    last = topics['/pgde/generation'][-1]
    return bodies, [m.id for m in last.population], list(last.population_fitness)


def message_bytes(bag, topic):
    """Bytes of a topic's serialised messages in a bag."""
    from mcap.reader import make_reader
    with open(bag, 'rb') as f:
        return sum(len(message.data) for _s, _c, message in make_reader(f).iter_messages(topics=[topic]))


def shared_memory_maps(pid):
    with open(f'/proc/{pid}/maps') as maps:
        return [line.split()[-1] for line in maps if '/dev/shm/fastrtps' in line]


@pytest.mark.slow
def test_evaluators_on_another_host_give_the_run_of_one_host(two_hosts, processes, tmp_path):
    assert two_hosts.interfaces('workers') == sorted(['lo', two_hosts.links['workers']])
    assert two_hosts.interfaces('head') == sorted(['lo', two_hosts.links['head']])
    for role in ('workers', 'head'):  # the veth's own subnet and nothing else: no default route out
        routes = _ip('-n', two_hosts.names[role], 'route', 'show').stdout.strip().splitlines()
        assert len(routes) == 1 and routes[0].startswith('10.231.7.0/24 dev '), routes
    env = dict(os.environ, **MULTI_HOST_ENV)

    workers = start_workers(processes, lambda argv: two_hosts.argv('workers', argv), 'two-hosts', env)
    remote = run_evolver(processes, lambda argv: two_hosts.argv('head', argv), tmp_path / 'two-hosts', 'remote', env)
    sent, received = two_hosts.counters('head')
    assert not any(shared_memory_maps(n.pid) for n in workers), 'shared memory transport is off'
    evaluations = remote['/pgde/evaluations']
    assert {e.evaluator for e in evaluations} <= {'/pgde/worker_a', '/pgde/worker_b'} and len(evaluations) == 8
    # Every goal and result crossed the veth: the head sent at least the candidate bodies' bytes and
    # received at least the evaluations' (each result carries one), besides discovery's traffic.
    bag = tmp_path / 'two-hosts' / 'remote.mcap'
    print(f'veth of the head: {sent} bytes sent, {received} received; the bag\'s candidates '
          f'{message_bytes(bag, "/pgde/candidates")} bytes, evaluations {message_bytes(bag, "/pgde/evaluations")}')
    assert sent > message_bytes(bag, '/pgde/candidates'), (sent, received)
    assert received > message_bytes(bag, '/pgde/evaluations'), (sent, received)
    for node in workers:
        node.stop()

    start_workers(processes, lambda argv: argv, 'one-host')  # the same nodes on one host: loopback discovery
    local = run_evolver(processes, lambda argv: argv, tmp_path / 'one-host', 'local')
    assert evaluated(remote) == evaluated(local)
    assert any(e.body.origin == 'diffusion' for e in evaluations), 'the generator across the veth made offspring'
