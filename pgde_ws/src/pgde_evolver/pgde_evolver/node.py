"""`ros2 run pgde_evolver evolver`: the PGDE loop over ROS.

The loop (pgde_evolver.loop) runs in the main thread; an executor thread spins the node.  The
loop's evaluate_batch is an EvaluatorPool over every EvaluateMorphology server on the graph, its
generate is the generate_offspring service.  When none is on the graph after a short wait and
``spawn_local`` is on, the node starts local ones as child processes and stops them at the end.
The run is recorded to <output_dir>/<run_id>.mcap as it goes and published on the topics of the
contract (candidates, evaluations, generation, best_body_image).

Failing fast: a local node that exits while the evolver waits for it to come up stops the start-up
at once, with the node's last output line and its log.  SIGINT and SIGTERM stop a run cleanly
(never in the middle of a bag write): the evolver says after which generation, that the bag is
complete up to there, and the command that resumes it, and exits 128 + the signal (130 for Ctrl-C).
"""

from __future__ import annotations

import contextlib
import os
import shlex
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rcl_interfaces.msg import ParameterDescriptor

from pgde_core.processes import NodeProcess, clean_shm, node_argv
from pgde_interfaces.msg import Evaluation, Generation, MorphologyBatch
from sensor_msgs.msg import Image

from . import messages
from .config import PARAMETERS, EvolutionConfig
from .bag import read_run
from .loop import default_run_id, run_evolution
from .recording import BagRecorder, default_bag_path, resumed_bag_path
from .ros_clients import EvaluatorPool, GeneratorClient
from .stop_signals import StopSignals

DEFAULT_NAMESPACE = '/pgde'

# Parameters of the node itself (the run's parameters come from config.PARAMETERS).
NODE_PARAMETERS = {
    'output_dir': ('pgde_runs', 'Directory for the run: <run_id>.mcap, the report and child-node logs.'),
    'resume': ('', 'Path of a bag to continue: the run resumes after its last complete generation.'),
    'spawn_local': (True, 'Start local evaluator/generator nodes when none is on the graph after discovery_wait_s.'),
    'local_evaluators': (0, 'Number of local evaluators to start (0 = number of CPU cores).'),
    'evaluator_mode': ('ppo', 'Mode of local evaluators: "ppo" (paper setup) or the cheap open-loop mode.'),
    'discovery_wait_s': (3.0, 'Seconds to look for evaluators and a generator before starting local ones.'),
    'feedback_timeout_s': (60.0, 'A goal whose evaluator gives no feedback for this long is re-sent elsewhere.'),
    'goal_timeout_s': (0.0, 'A goal running longer than this is re-sent (0 = no limit; feedback still guards).'),
    'max_goal_attempts': (5, 'Attempts per body before it is recorded as a failed evaluation.'),
    'generator_timeout_s': (120.0, 'Seconds to wait for one generate_offspring answer.'),
    'report': (True, 'Write the report (PNGs) to <output_dir>/<run_id>_report at the end.'),
}


class ParameterError(ValueError):
    pass


class StartupError(RuntimeError):
    """A local node the evolver started exited before it came up."""


def last_line(text: str) -> str:
    """The last non-blank line of a node's output: where it says why it stopped."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else '(no output)'


def ros_value(value) -> str:
    """A parameter value as ``-p name:=VALUE`` reads it back (ROS's YAML literals)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return repr(value) if isinstance(value, float) else str(value)


class EvolverNode(Node):
    def __init__(self, **node_kwargs):
        node_kwargs.setdefault('namespace', DEFAULT_NAMESPACE)
        super().__init__('evolver', **node_kwargs)
        self.config, self.opts = self._declare_parameters()
        latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_candidates = self.create_publisher(MorphologyBatch, 'candidates', 10)
        self.pub_evaluations = self.create_publisher(Evaluation, 'evaluations', 100)
        self.pub_generation = self.create_publisher(Generation, 'generation', latched)
        # Latched too, but only the latest picture matters to a viewer that joins.
        self.pub_best_body_image = self.create_publisher(
            Image, 'best_body_image', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                 durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.children: List[NodeProcess] = []
        self.pool: Optional[EvaluatorPool] = None              # set by run()
        self.generator_client: Optional[GeneratorClient] = None
        # How far the run got, for the message of an interrupted run.
        self.bag_path: Optional[Path] = None
        self.last_summary = None
        self.run_finished = False

    # -- parameters: declared in one place, checked before anything starts -------------------
    def _declare_parameters(self):
        defaults = EvolutionConfig().to_dict()
        values = {}
        for name, default in list(defaults.items()) + [(k, v[0]) for k, v in NODE_PARAMETERS.items()]:
            if name == 'record_dir':
                continue  # the node's output_dir is the recorder's directory
            text = PARAMETERS.get(name) or NODE_PARAMETERS[name][1]
            try:
                values[name] = self.declare_parameter(name, default, ParameterDescriptor(description=text)).value
            except Exception as exc:  # rclpy's InvalidParameterTypeException and friends
                raise ParameterError(f'parameter {name}: {exc}') from None
        unknown = sorted(set(self._parameter_overrides) - set(values) - {'use_sim_time'})
        if unknown:
            raise ParameterError(f'unknown parameter(s): {", ".join(unknown)}')
        run = {k: values[k] for k in defaults if k != 'record_dir'}
        run['record_dir'] = values['output_dir']
        try:
            config = EvolutionConfig.from_dict(run)
        except (TypeError, ValueError) as exc:
            raise ParameterError(str(exc)) from None
        opts = {k: values[k] for k in NODE_PARAMETERS}
        for name in ('discovery_wait_s', 'feedback_timeout_s', 'goal_timeout_s', 'generator_timeout_s'):
            if opts[name] < 0:
                raise ParameterError(f'parameter {name}={opts[name]}: must be >= 0')
        if opts['local_evaluators'] < 0 or opts['max_goal_attempts'] < 1:
            raise ParameterError('parameter local_evaluators must be >= 0 and max_goal_attempts >= 1')
        return config, opts

    # -- observers: the contract's topics ----------------------------------------------------
    def on_candidates(self, generation, candidates):
        self.pub_candidates.publish(messages.batch_to_msg(generation, candidates))

    def on_evaluation(self, result):
        self.pub_evaluations.publish(messages.evaluation_to_msg(result, self.config.task))

    def on_generation(self, summary):
        self.pub_generation.publish(messages.summary_to_msg(summary))
        image = messages.best_body_image_msg(summary, self.get_clock().now().nanoseconds)
        if image is not None:
            self.pub_best_body_image.publish(image)
        self.last_summary = summary

    # -- local nodes ---------------------------------------------------------------------------
    def _start_child(self, package: str, executable: str, node_name: str, params: dict, log_dir: Path):
        argv = node_argv(package, executable, node_name, params, namespace=self.get_namespace())
        child = NodeProcess(argv, log_path=log_dir / f'{node_name}.log', name=node_name).start()
        self.children.append(child)
        self.get_logger().info(f'started local {package}/{executable} as {node_name} (pid {child.pid})')

    def _wait_for_local(self, ready: Callable, timeout_s: float):
        """Poll ``ready()`` until it gives something true or ``timeout_s`` passes; a local node that
        exits meanwhile raises StartupError at once, with its last output line and its log."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = ready()
            if found or time.monotonic() >= deadline:
                return found
            dead = [child for child in self.children if not child.alive()]
            if dead:
                raise StartupError('\n'.join(
                    f'local node {child.name} exited during start-up (exit code {child.proc.returncode}): '
                    f'{last_line(child.output())} (log: {child.log_path})' for child in dead))
            time.sleep(0.1)

    def stop_children(self):
        stopped = False
        for child in self.children:
            stopped |= child.alive()
            child.stop()
        self.children.clear()
        if stopped:
            clean_shm()

    # -- the run -------------------------------------------------------------------------------
    def run(self, hold_signals: Callable = contextlib.nullcontext):
        """The whole run; ``hold_signals()`` guards each bag write (StopSignals.held)."""
        cfg, opts = self.config, self.opts
        out_dir = Path(opts['output_dir']).expanduser().resolve()
        resume = None
        if opts['resume']:
            # The run goes on with the parameters it was recorded with; the node's own
            # parameters (output_dir, evaluator handling, ...) still apply.
            contents = read_run(opts['resume'])
            cfg = self.config = contents.config()
            resume = contents.resume_state(cfg)
            self.get_logger().info(f'resuming {resume.run_id} after generation {resume.generation} '
                                   f'({resume.evaluations_used}/{cfg.budget} evaluations in the bag'
                                   + (f'; {contents.error}' if contents.error else '') + ')')
        cfg.run_id = cfg.run_id or default_run_id(cfg)
        log_dir = out_dir / f'{cfg.run_id}_logs'

        pool = EvaluatorPool(self, cfg.task, cfg.train_steps, feedback_timeout_s=opts['feedback_timeout_s'],
                             goal_timeout_s=opts['goal_timeout_s'], max_attempts=opts['max_goal_attempts'],
                             log=self.get_logger().warning)
        generator = GeneratorClient(self, timeout_s=opts['generator_timeout_s']) if cfg.settings.diffusion else None
        self.pool, self.generator_client = pool, generator  # kept for their statistics
        found = pool.wait_for_evaluators(opts['discovery_wait_s'])
        if not found and opts['spawn_local']:
            n = opts['local_evaluators'] or os.cpu_count() or 1
            for i in range(n):
                self._start_child('pgde_evaluator', 'evaluator', f'evaluator_{i}',
                                  {'mode': opts['evaluator_mode'], 'task': cfg.task}, log_dir)
            found = self._wait_for_local(lambda: pool.wait_for_evaluators(0.0), 120.0)
        if not found:
            raise RuntimeError('no evaluator on the graph (start one, or set spawn_local:=true)')
        self.get_logger().info(f'evaluators: {", ".join(sorted(found))}')
        if generator is not None and not generator.ready(opts['discovery_wait_s']) and opts['spawn_local']:
            self._start_child('pgde_generator', 'generator', 'generator', {}, log_dir)
            if not self._wait_for_local(lambda: generator.ready(0.0), 120.0):
                self.get_logger().warning('the local generator did not come up; diffusion offspring will '
                                          'fall back to mutation')

        if resume is not None:
            bag_path = resumed_bag_path(opts['resume'])   # starts with the old bag's content
            recorder = BagRecorder(bag_path, copy_from=opts['resume'], hold_signals=hold_signals)
        else:
            bag_path = default_bag_path(str(out_dir), cfg.run_id)
            recorder = BagRecorder(bag_path, hold_signals=hold_signals)
        self.bag_path = bag_path
        self.get_logger().info(f'recording to {bag_path}')
        try:
            result = run_evolution(cfg, pool.evaluate_batch, generator.generate if generator else None,
                                   observers=(recorder, self), resume=resume, progress=print)
        finally:
            recorder.close()
        self.run_finished = True
        for name, ev in sorted(pool.evaluators.items()):
            self.get_logger().info(f'{name}: {ev.stats["done"]} done, {ev.stats["lost"]} lost, '
                                   f'{ev.stats["rejected"]} rejected')
        if generator is not None and generator.call_s:
            self.get_logger().info(f'generator: {len(generator.call_s)} calls, {sum(generator.call_s):.1f} s')
        if pool.resent_goals:
            self.get_logger().info(f'{pool.resent_goals} goals were re-sent after an evaluator was lost')
        print(f'bag: {bag_path}')
        if opts['report']:
            from . import report
            report_dir = out_dir / f'{cfg.run_id}_report'
            report.main([str(bag_path), '--out', str(report_dir), '--gif-mode', opts['evaluator_mode']])
            print(f'report: {report_dir}')
        return result

    def resume_command(self) -> str:
        """The command that continues this run from its bag, with the node's own non-default parameters."""
        args = ['ros2', 'run', 'pgde_evolver', 'evolver', '--ros-args', '-p', f'resume:={self.bag_path}']
        for name, (default, _) in NODE_PARAMETERS.items():
            if name != 'resume' and self.opts[name] != default:
                args += ['-p', f'{name}:={ros_value(self.opts[name])}']
        return shlex.join(args)

    def interrupted_text(self, signum: Optional[int]) -> str:
        """What an interrupted run tells its user: how far it got, and how to go on."""
        why = f'interrupted ({signal.Signals(signum).name})' if signum else 'interrupted'
        if self.run_finished:
            return f'{why} after the run was complete (bag: {self.bag_path}); the report may be incomplete'
        if self.bag_path is None or not self.bag_path.exists():
            return f'{why} before the run started; nothing was recorded'
        s = self.last_summary
        where = (f'after generation {s.index} ({s.evaluations_used}/{s.budget} evaluations); '
                 f'the bag is complete up to there' if s is not None else
                 'before generation 0 was complete; the bag holds the evaluations finished so far')
        return f'{why} {where}: {self.bag_path}\nresume with: {self.resume_command()}'


def print_help():
    print('usage: ros2 run pgde_evolver evolver [--ros-args [--params-file FILE] [-p NAME:=VALUE ...]]\n\n'
          'Runs one PGDE (or baseline) evolution over ROS.  Parameters:')
    for name, text in list(PARAMETERS.items()) + [(k, v[1]) for k, v in NODE_PARAMETERS.items()]:
        if name == 'record_dir':
            continue
        default = NODE_PARAMETERS[name][0] if name in NODE_PARAMETERS else getattr(EvolutionConfig(), name)
        print(f'  {name} (default {default!r}): {text}')
    print('\nParams files ship in share/pgde_evolver/params: quick.yaml (the main job), paper.yaml.')


def main(args=None):
    argv = sys.argv if args is None else args
    user_args = rclpy.utilities.remove_ros_args(argv)[1:]
    if any(a in ('-h', '--help') for a in user_args):
        print_help()
        return 0
    # Our own SIGINT/SIGTERM handling: rclpy's would invalidate the context under the running loop.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    with StopSignals().installed() as stop:
        return _run_node(stop)


def _run_node(stop: StopSignals) -> int:
    try:
        node = EvolverNode()
    except ParameterError as exc:
        print(f'evolver: refused to start: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    code = 0
    try:
        node.run(hold_signals=stop.held)
    except KeyboardInterrupt:
        signum = stop.signum or signal.SIGINT
        print('evolver: ' + node.interrupted_text(signum).replace('\n', '\nevolver: '), file=sys.stderr, flush=True)
        code = 128 + signum
    except ExternalShutdownException:
        code = 130
    except (RuntimeError, ValueError, OSError) as exc:
        print('evolver: ' + str(exc).replace('\n', '\nevolver: '), file=sys.stderr)
        code = 1
    finally:
        stop.stopping()
        node.stop_children()
        executor.shutdown()
        spinner.join(10)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
