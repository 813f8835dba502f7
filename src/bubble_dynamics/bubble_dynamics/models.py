"""The paper's learned models (appendix A.2, A.5) and its baselines, in one batched interface.

Shapes: tactile maps (B, 2, 20, 25) in metres (channel 0 left, 1 right); wrench (B, 6) N and
N m at the grasp frame; grasp pose r (B, 6) and tool pose q (B, 6) as position + axis-angle
(bubble_dynamics.poses); action (B, 4) (grasp width, dy, dz, dphi); object embedding z
(B, 10) from the tool model's points. Every model maps (state, z, action) to the next state,
so the controller rolls any of them forward the same way:

    state = model.observe(tactile, wrench, grasp_pose, tool_pose)
    state = model.step(state, z, action)      # z = model.embed_objects(points)[tool]

Choices where the paper is silent, documented here: every input is normalised with the
training set's statistics (kept in the model's buffers, so in its checkpoint); the membrane
dynamics MLP predicts the change of the embedding and of the normalised wrench (the next
state is the current one plus the output), so that "nothing changes" is its zero output;
the grasp pose always moves by the robot action model, plus the learned correction of the
membrane and object-pose models only where that correction was trained (`grasp_correction`,
set from the training's grasp-pose loss weight and kept in the checkpoint): an untrained
correction head outputs noise of the grasp pose's whole spread, which the controller's
rollouts would take as the next grasp.

The pose readout (ours; `PoseReadout`, pivoting membrane and linear models): the angle of
the tool's axis in hand, read from a membrane state (its embedding, wrench and the tool's
embedding) by a small MLP, trained after the dynamics on the observed states with their
recorded tool poses. The membranes see the axis as a line: an imprint does not tell the
tool's two ends apart, so the readout gives the angle modulo 180 degrees, and a turn
between two readouts (`read_turn`) is taken within +-90 degrees. On predicted states it can
stand in for the paper's ICP on decoded maps in the controller's predicted turn
(bubble_mppi.controller, `predicted_pose`), which is only as good as ICP on a 25x20 map and
the contact projection at a predicted grasp and wrench allow; it knows only the angles its
training data reached.
"""

from dataclasses import dataclass, replace
import math

from bubble_dynamics.poses import action_delta, pose_error, robot_action
from bubble_perception.se3_torch import matrix_to_pose6, pose6_to_matrix
import torch
from torch import nn

TACTILE_SHAPE = (2, 20, 25)  # (membranes, height, width): the 25x20 maps
EMBEDDING_SIZE = 15
OBJECT_EMBEDDING_SIZE = 10
WRENCH_SIZE = POSE_SIZE = 6
ACTION_SIZE = 4
HIDDEN = 200
MEMBRANE_INPUT = EMBEDDING_SIZE + WRENCH_SIZE + POSE_SIZE + OBJECT_EMBEDDING_SIZE + ACTION_SIZE
MEMBRANE_OUTPUT = EMBEDDING_SIZE + WRENCH_SIZE + POSE_SIZE
MODEL_KINDS = ('membrane', 'linear', 'object_pose', 'fixed', 'jacobian')
READOUT_INPUT = EMBEDDING_SIZE + WRENCH_SIZE + OBJECT_EMBEDDING_SIZE


@dataclass
class State:
    """A batch of states; fields a model does not use are None.

    embedding (B, 15) tactile embedding; tactile (B, 2, 20, 25) m, the observed maps (set
    by observe, cleared by step: decode the embedding for predicted ones); wrench (B, 6);
    grasp_pose (B, 6); tool_pose (B, 6), tool in the grasp frame.
    """

    wrench: torch.Tensor
    grasp_pose: torch.Tensor
    embedding: torch.Tensor = None
    tactile: torch.Tensor = None
    tool_pose: torch.Tensor = None


class Normalization(nn.Module):
    """Per-feature mean and standard deviation of the training data, as buffers.

    Tactile maps get one mean and deviation per membrane; the vectors one per component.
    """

    FIELDS = {'tactile': (2, 1, 1), 'wrench': (6,), 'grasp_pose': (6,), 'action': (4,),
              'tool_pose': (6,)}

    def __init__(self):
        super().__init__()
        for name, shape in self.FIELDS.items():
            self.register_buffer(f'{name}_mean', torch.zeros(shape))
            self.register_buffer(f'{name}_std', torch.ones(shape))

    @classmethod
    def fit(cls, data):
        """Return the statistics of a dict of training tensors (fields of FIELDS)."""
        norm = cls()
        for name in cls.FIELDS:
            if data.get(name) is None:
                continue
            values = data[name].double()
            if values.dim() == 2:  # rows with NaN (a tool pose not recorded) do not count
                values = values[~torch.isnan(values).any(1)]
            if len(values) < 2:
                continue
            dims = (0, 2, 3) if name == 'tactile' else (0,)
            mean = values.mean(dims)
            std = values.std(dims).clamp(min=1e-6)
            shape = cls.FIELDS[name]
            getattr(norm, f'{name}_mean').copy_(mean.reshape(shape))
            getattr(norm, f'{name}_std').copy_(std.reshape(shape))
        return norm

    def forward(self, name, values):
        """Return normalised values of a field."""
        return (values - getattr(self, f'{name}_mean')) / getattr(self, f'{name}_std')

    def inverse(self, name, values):
        """Return the field's values in its units from normalised ones."""
        return values * getattr(self, f'{name}_std') + getattr(self, f'{name}_mean')


class Deconvolution(nn.ConvTranspose2d):
    """A stride-1 unpadded transposed convolution, computed as the convolution it equals.

    The full convolution with the flipped, transposed kernel gives the same maps. On the
    CPU, oneDNN runs that fully padded convolution several times faster in the channels-last
    layout than in the default one, or than conv_transpose2d, for the batches of a control
    step and of training (`benchmarks/control_step.py`); so maps and kernel go channels
    last, and the maps come out so (a layout: same shape, same values). The parameters, so
    the checkpoints, are the layer's own.
    """

    def __init__(self, channels_in, channels_out, kernel_size):
        super().__init__(channels_in, channels_out, kernel_size)  # stride 1, no padding

    def forward(self, maps):
        kernel = self.weight.flip(2, 3).transpose(0, 1).contiguous(
            memory_format=torch.channels_last)
        padding = (self.kernel_size[0] - 1, self.kernel_size[1] - 1)
        return nn.functional.conv2d(maps.contiguous(memory_format=torch.channels_last),
                                    kernel, self.bias, padding=padding)


def _conv_block(channels_in, channels_out, transpose=False):
    conv = Deconvolution if transpose else nn.Conv2d
    return [conv(channels_in, channels_out, 5), nn.BatchNorm2d(channels_out), nn.ReLU()]


class TactileEncoder(nn.Module):
    """Three 5x5 convolutions and a linear layer: (B, 2, 20, 25) -> (B, 15) (fig. A.1)."""

    def __init__(self, channels=(16, 32, 32)):
        super().__init__()
        layers, previous = [], TACTILE_SHAPE[0]
        for width in channels:
            layers += _conv_block(previous, width)
            previous = width
        self.features = nn.Sequential(*layers)
        # each unpadded 5x5 convolution trims 4 pixels: 20x25 -> 8x13
        self.feature_shape = (previous, TACTILE_SHAPE[1] - 12, TACTILE_SHAPE[2] - 12)
        self.linear = nn.Linear(previous * self.feature_shape[1] * self.feature_shape[2],
                                EMBEDDING_SIZE)

    def forward(self, maps):
        return self.linear(self.features(maps).flatten(1))


class TactileDecoder(nn.Module):
    """A linear layer and two deconvolutions: (B, 15) -> (B, 2, 20, 25) (fig. A.1)."""

    def __init__(self, channels=(32, 16)):
        super().__init__()
        # two 5x5 deconvolutions grow 12x17 back to 20x25
        self.start_shape = (channels[0], TACTILE_SHAPE[1] - 8, TACTILE_SHAPE[2] - 8)
        size = channels[0] * self.start_shape[1] * self.start_shape[2]
        self.linear = nn.Sequential(nn.Linear(EMBEDDING_SIZE, size), nn.BatchNorm1d(size),
                                    nn.ReLU())
        self.deconvolutions = nn.Sequential(
            *_conv_block(channels[0], channels[1], transpose=True),
            Deconvolution(channels[1], TACTILE_SHAPE[0], 5))

    def forward(self, embedding):
        maps = self.deconvolutions(self.linear(embedding).view(-1, *self.start_shape))
        return maps.contiguous()  # the default layout for whoever views it flat


class TactileAutoencoder(nn.Module):
    """Encoder and decoder in metres on the outside, normalised maps inside."""

    def __init__(self, normalization=None):
        super().__init__()
        self.normalization = normalization or Normalization()
        self.encoder, self.decoder = TactileEncoder(), TactileDecoder()

    def encode(self, tactile):
        """Return embeddings (B, 15) of tactile maps (B, 2, 20, 25) m."""
        return self.encoder(self.normalization('tactile', tactile))

    def decode(self, embedding):
        """Return tactile maps (B, 2, 20, 25) m of embeddings (B, 15)."""
        return self.normalization.inverse('tactile', self.decoder(embedding))


class PointNet(nn.Module):
    """PointNet with its classifier's last layer replaced by a linear layer to 10 (A.2).

    (T, P, 3) tool model points (tool frame, m) -> (T, 10), one embedding per tool. The
    point-wise layers are 1x1 convolutions; a max over the points makes it order-free.
    Our widths are a quarter of the classifier's (64-128-256, then 128-64): a handful of
    tools does not need 1024 features, and the checkpoints stay small. The head has no
    batch norm: its batch is the few tool models of a batch, often one.
    """

    def __init__(self, widths=(64, 128, 256), head=(128, 64)):
        super().__init__()
        layers, previous = [], 3
        for width in widths:
            layers += [nn.Conv1d(previous, width, 1), nn.BatchNorm1d(width), nn.ReLU()]
            previous = width
        self.pointwise = nn.Sequential(*layers)
        layers = []
        for width in head:
            layers += [nn.Linear(previous, width), nn.ReLU()]
            previous = width
        self.head = nn.Sequential(*layers, nn.Linear(previous, OBJECT_EMBEDDING_SIZE))

    def forward(self, points):
        # centimetres keep the first layer's inputs near unit scale
        features = self.pointwise(points.transpose(1, 2) * 100.0)
        return self.head(features.max(dim=2).values)


def mlp(inputs, outputs, hidden=(HIDDEN, HIDDEN)):
    """Return the paper's dynamics MLP: ReLU hidden layers of 200, linear output."""
    layers, previous = [], inputs
    for width in hidden:
        layers += [nn.Linear(previous, width), nn.ReLU()]
        previous = width
    return nn.Sequential(*layers, nn.Linear(previous, outputs))


def axis_difference(angle):
    """Return differences of axis angles (rad, tensor) wrapped into [-pi/2, pi/2)."""
    return torch.remainder(angle + math.pi / 2, math.pi) - math.pi / 2


class PoseReadout(nn.Module):
    """The tool axis's angle in hand of membrane states: MLP 31 -> 200 -> 200 -> 2.

    Inputs: embedding (B, 15), normalised wrench (B, 6), object embedding z (B, 10).
    Output: (cos 2a, sin 2a) of the angle a in bubble_msgs_py.pose.tool_angle's
    convention, which is a's axis whichever way the tool points (see the module).
    """

    def __init__(self):
        super().__init__()
        self.net = mlp(READOUT_INPUT, 2)

    def forward(self, embedding, wrench, z):
        """Return the unnormalised (cos 2a, sin 2a) (B, 2) of the tool angle a."""
        return self.net(torch.cat([embedding, wrench, z], -1))


class DynamicsModel(nn.Module):
    """The interface every model shares; subclasses set `kind` and implement `step`."""

    kind = None
    uses_tactile = False      # needs the tactile autoencoder and tactile maps
    uses_tool_pose = False    # needs the tool pose in its state
    uses_objects = False      # needs the object embedding

    def __init__(self, autoencoder=None, normalization=None):
        super().__init__()
        self.autoencoder = autoencoder
        self.normalization = normalization or Normalization()
        self.objects = PointNet() if self.uses_objects else None
        self.grasp_correction = False  # see the module docstring; make_model sets it
        self.readout = None  # a PoseReadout where one was trained; make_model sets it

    def observe(self, tactile=None, wrench=None, grasp_pose=None, tool_pose=None):
        """Return the `State` of observations (B, ...) as this model sees them."""
        embedding = None
        if self.autoencoder is not None and tactile is not None:
            embedding = self.autoencoder.encode(tactile)
        return State(wrench, grasp_pose, embedding, tactile, tool_pose)

    def embed_objects(self, points):
        """Return object embeddings (T, 10) of tool models (T, P, 3); None if unused."""
        return self.objects(points) if self.objects is not None else None

    def decode(self, state):
        """Return the state's tactile maps (B, 2, 20, 25) m (decoded if predicted)."""
        if state.tactile is not None:
            return state.tactile
        return self.autoencoder.decode(state.embedding)

    def step(self, state, z, action):
        """Return the next `State` after actions (B, 4) from states, objects z (B, 10)."""
        raise NotImplementedError

    def read_out(self, state, z):
        """Return the pose readout's (cos 2a, sin 2a) (B, 2) of states' tool angles a."""
        if self.readout is None:
            raise ValueError(f'this {self.kind} model has no trained pose readout')
        return self.readout(state.embedding, self.normalization('wrench', state.wrench), z)

    def read_angle(self, state, z):
        """Return the pose readout's tool axis angles in hand (B,) rad, in [-pi/2, pi/2)."""
        direction = self.read_out(state, z)
        return torch.atan2(direction[..., 1], direction[..., 0]) / 2

    def read_turn(self, state, z, states, zs):
        """Return the readout's turns (B,) rad from `state` (batch 1) to `states` (B).

        Within [-pi/2, pi/2): the readout gives the axis, and no action turns a tool in
        hand by half a turn. `z` (1, 10) and `zs` (B, 10): their object embeddings.
        """
        return axis_difference(self.read_angle(states, zs) - self.read_angle(state, z))

    def _next_grasp(self, state, action, correction):
        """Return the next grasp pose (B, 6): the robot action model's, corrected if trained.

        `correction` (B, 6): the network's correction in units of the training set's
        grasp-pose deviation.
        """
        grasp = robot_action(state.grasp_pose, action)
        if self.grasp_correction:
            grasp = grasp + correction * self.normalization.grasp_pose_std
        return grasp

    def _inputs(self, state, z, action, first):
        norm = self.normalization
        return torch.cat([first, norm('wrench', state.wrench),
                          norm('grasp_pose', state.grasp_pose), z,
                          norm('action', action)], -1)


class MembraneDynamics(DynamicsModel):
    """MLP 41 -> 200 -> 200 -> 27: next embedding, next wrench, grasp-pose correction."""

    kind, uses_tactile, uses_objects = 'membrane', True, True

    def __init__(self, autoencoder=None, normalization=None):
        super().__init__(autoencoder, normalization)
        self.net = mlp(MEMBRANE_INPUT, MEMBRANE_OUTPUT)

    def step(self, state, z, action):
        out = self.net(self._inputs(state, z, action, state.embedding))
        d_embedding, d_wrench, correction = out.split(
            [EMBEDDING_SIZE, WRENCH_SIZE, POSE_SIZE], -1)
        norm = self.normalization
        wrench = norm.inverse('wrench', norm('wrench', state.wrench) + d_wrench)
        return State(wrench, self._next_grasp(state, action, correction),
                     state.embedding + d_embedding)


class LinearDynamics(DynamicsModel):
    """Bubble Linear Dynamics: [p_emb, w]_{t+1} = A [p_emb, w, r, z, a]_t, A 21x41, no bias.

    The grasp pose follows the robot action model.
    """

    kind, uses_tactile, uses_objects = 'linear', True, True

    def __init__(self, autoencoder=None, normalization=None):
        super().__init__(autoencoder, normalization)
        self.net = nn.Linear(MEMBRANE_INPUT, EMBEDDING_SIZE + WRENCH_SIZE, bias=False)

    def step(self, state, z, action):
        out = self.net(self._inputs(state, z, action, state.embedding))
        embedding, wrench = out.split([EMBEDDING_SIZE, WRENCH_SIZE], -1)
        return State(self.normalization.inverse('wrench', wrench),
                     robot_action(state.grasp_pose, action), embedding)


class ObjectPoseDynamics(DynamicsModel):
    """Object Pose Dynamics: (q, w, r, z, a) 32 -> 200 -> 200 -> 18 (fig. A.2, A.3 C)."""

    kind, uses_tool_pose, uses_objects = 'object_pose', True, True

    def __init__(self, autoencoder=None, normalization=None):
        super().__init__(None, normalization)
        self.net = mlp(POSE_SIZE + WRENCH_SIZE + POSE_SIZE + OBJECT_EMBEDDING_SIZE
                       + ACTION_SIZE, POSE_SIZE + WRENCH_SIZE + POSE_SIZE)

    def step(self, state, z, action):
        norm = self.normalization
        first = norm('tool_pose', state.tool_pose)
        out = self.net(self._inputs(state, z, action, first))
        d_pose, d_wrench, correction = out.split([POSE_SIZE, WRENCH_SIZE, POSE_SIZE], -1)
        tool = norm.inverse('tool_pose', first + d_pose)
        wrench = norm.inverse('wrench', norm('wrench', state.wrench) + d_wrench)
        return State(wrench, self._next_grasp(state, action, correction), tool_pose=tool)


class FixedModel(DynamicsModel):
    """Fixed Model: the membranes and the wrench stay; the grasp follows the action."""

    kind, uses_tactile = 'fixed', True

    def step(self, state, z, action):
        return replace(state, grasp_pose=robot_action(state.grasp_pose, action))


class JacobianModel(DynamicsModel):
    """Jacobian: the tool stays fixed in the world while the grasp frame moves.

    So the tool pose in the new grasp frame is delta^-1 q; the wrench stays.
    """

    kind, uses_tool_pose = 'jacobian', True

    def step(self, state, z, action):
        tool = torch.linalg.inv(action_delta(action)) @ pose6_to_matrix(state.tool_pose)
        return replace(state, grasp_pose=robot_action(state.grasp_pose, action),
                       tool_pose=matrix_to_pose6(tool))


MODELS = {cls.kind: cls for cls in (MembraneDynamics, LinearDynamics, ObjectPoseDynamics,
                                    FixedModel, JacobianModel)}
LEARNED = ('membrane', 'linear', 'object_pose')
CORRECTED = ('membrane', 'object_pose')  # the models with a grasp-pose correction head
READOUT_KINDS = ('membrane', 'linear')  # the models that predict membrane embeddings
# the pivoting cost's goal is the angle in hand, which the readout gives; the drawing cost
# needs the nib's position, which it does not
READOUT_TASKS = ('pivoting',)


def make_model(kind, autoencoder=None, normalization=None, grasp_correction=False,
               pose_readout=False):
    """Return a model of a kind of MODEL_KINDS.

    `grasp_correction`: apply the learned grasp-pose correction (models that have one).
    `pose_readout`: give it a `PoseReadout` (membrane and linear models).
    """
    if kind not in MODELS:
        raise ValueError(f'unknown model {kind!r}; models: {MODEL_KINDS}')
    model = MODELS[kind](autoencoder, normalization)
    model.grasp_correction = grasp_correction and kind in CORRECTED
    if pose_readout and kind in READOUT_KINDS:
        model.readout = PoseReadout()
    return model


def tool_pose_loss(predicted, target, points):
    """Equation 1 between predicted and target tool poses (B, 6) over model points."""
    return pose_error(predicted, target, points).mean()
