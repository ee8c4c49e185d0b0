"""Generator node: serves ``generate_offspring`` (pgde_interfaces/srv/GenerateOffspring).

``ros2 run pgde_generator generator`` (namespace /pgde unless remapped with
``--ros-args -r __ns:=/other``).  Each request is mapped onto
OffspringGenerator.generate(); any failure is answered with ok=false and the
reason, never by a crash.
"""

from __future__ import annotations

import math
from dataclasses import fields

import rclpy
import torch
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rcl_interfaces.msg import ParameterDescriptor

from pgde_core import InvalidBodyError
from pgde_core.ros_conversion import body_from_msg, body_to_msg
from pgde_interfaces.srv import GenerateOffspring

from .generator import DEFAULT_BINARY_TOP_FRACTION, GeneratorError, GuidanceConfig, OffspringGenerator

DEFAULT_NAMESPACE = '/pgde'
_CFG = {f.name: f.default for f in fields(GuidanceConfig)}
# name -> (default, description): every ROS parameter of the node, in one place.
PARAMETERS = {
    'weights': ('', 'prior weights file (.pt from pgde_generator.pretrain); empty = the shipped prior'),
    'lambda': (_CFG['lam'], 'base guidance scale lambda (eq. 8)'),
    'rho': (_CFG['rho'], 'floor of the confidence scaling, lambda_t = lambda * max(rho, conf) (eq. 8)'),
    't_thresh': (_CFG['t_thresh'], 'guidance acts only at reverse diffusion steps t <= t_thresh'),
    'eps': (_CFG['eps'], 's_phi is clipped to [eps, 1 - eps] before the entropy of conf (eq. 6)'),
    'regressor_batches': (_CFG['regressor_batches'], 'the regressor trains on this many latest evaluated batches, '
                          'each with its own rank targets (1: the latest only, the paper\'s reading)'),
    'start_from': (_CFG['start_from'], 'where reverse diffusion starts: "noise" (x_T, the paper) or "elite" (one of '
                   'the 10 best bodies evaluated so far, noised to step start_t; a deviation)'),
    'start_t': (_CFG['start_t'], 'the step an elite body is noised to when start_from is "elite"'),
}


def _bodies(msgs, what: str) -> list:
    out = []
    for j, m in enumerate(msgs):
        try:
            out.append(body_from_msg(m, validate=False))  # validity is checked (with its index) by generate()
        except InvalidBodyError as exc:
            raise GeneratorError(f'{what}, body {j}: {exc}')
    return out


def request_to_kwargs(req) -> dict:
    """GenerateOffspring.Request -> keyword arguments of OffspringGenerator.generate()."""
    sizes = [int(n) for n in req.history_batch_sizes]
    if sum(sizes) != len(req.history_bodies) or len(req.history_fitness) != len(req.history_bodies):
        raise GeneratorError(f'history_batch_sizes sum to {sum(sizes)} but there are {len(req.history_bodies)} '
                             f'history bodies and {len(req.history_fitness)} history fitness values')
    hist_bodies, hist_fitness = _bodies(req.history_bodies, 'history'), list(req.history_fitness)
    history, start = [], 0
    for n in sizes:
        history.append((hist_bodies[start:start + n], hist_fitness[start:start + n]))
        start += n
    history.append((_bodies(req.evaluated, 'evaluated'), list(req.fitness)))
    if (req.height == 0) != (req.width == 0):
        raise GeneratorError(f'height and width must both be 0 (the prior\'s size) or both set, '
                             f'got {req.height}x{req.width}')
    return dict(
        run_id=req.run_id, generation=int(req.generation), history=history,
        # A seen entry may carry only its id (height = width = 0): the evolver knows ids, not bodies.
        seen=[m.id if m.height == 0 and m.width == 0 else body_from_msg(m, validate=False) for m in req.seen],
        count=int(req.count), seed=int(req.seed), regressor_seed=int(req.regressor_seed),
        label_mode=req.label_mode or 'soft',
        binary_top_fraction=req.binary_top_fraction or DEFAULT_BINARY_TOP_FRACTION,
        use_confidence=bool(req.use_confidence), use_guidance=bool(req.use_guidance),
        shape=(int(req.height), int(req.width)) if req.height else None,
    )


class GeneratorNode(Node):
    def __init__(self, **kwargs):
        kwargs.setdefault('namespace', DEFAULT_NAMESPACE)  # a command-line __ns remap still wins
        super().__init__('generator', **kwargs)
        values = {name: self.declare_parameter(name, default, ParameterDescriptor(description=text)).value
                  for name, (default, text) in PARAMETERS.items()}
        config = GuidanceConfig(lam=float(values['lambda']), rho=float(values['rho']),
                                t_thresh=int(values['t_thresh']), eps=float(values['eps']),
                                regressor_batches=int(values['regressor_batches']),
                                start_from=str(values['start_from']), start_t=int(values['start_t']))
        self.generator = OffspringGenerator(config, weights=values['weights'] or None)
        self.srv = self.create_service(GenerateOffspring, 'generate_offspring', self._on_request)
        self.get_logger().info(f'serving {self.srv.srv_name} with prior {self.generator.prior.path}; {config}')

    def _on_request(self, req, resp):
        try:
            kwargs = request_to_kwargs(req)
            if kwargs['shape'] is None:
                kwargs['shape'] = self.generator.shape
            result = self.generator.generate(**kwargs)
        except Exception as exc:  # noqa: BLE001 - any failure is an answer, never a crash
            resp.ok, resp.error = False, str(exc) if isinstance(exc, ValueError) else f'internal error: {exc!r}'
            self.get_logger().warning(f'run {req.run_id!r} generation {req.generation}: {resp.error}')
            return resp
        resp.ok, resp.error = True, ''
        resp.bodies = [body_to_msg(b, origin='diffusion') for b in result.bodies]
        resp.preference, resp.confidence = result.preference, result.confidence
        resp.regressor_loss = result.regressor_loss
        resp.mean_confidence = result.mean_confidence
        resp.valid_raw_fraction = result.valid_raw_fraction
        conf = 'n/a' if math.isnan(result.mean_confidence) else f'{result.mean_confidence:.3f}'
        self.get_logger().info(
            f'run {req.run_id!r} generation {req.generation}: {len(result.bodies)} bodies, regressor loss '
            f'{result.regressor_loss:.4f}, mean confidence {conf}, valid raw {result.valid_raw_fraction:.2f}')
        return resp


def main(args=None) -> None:
    torch.set_num_threads(1)
    rclpy.init(args=args)
    node = None
    try:
        node = GeneratorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
