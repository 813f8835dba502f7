"""Training with PyTorch Lightning (appendix A.2): the tactile autoencoder, then each model.

First the tactile autoencoder on the tactile maps of every task (MSE reconstruction); then,
with it frozen, each learned dynamics model of each task, with the paper's loss

    L = a1 MSE(p_t+1) + a2 MSE(w_t+1) + a3 MSE(r_t+1),   (a1, a2, a3) = (1, 1e-4, 0)

with the tactile maps in millimetres and the wrench in N and N m (the object-pose model
replaces the tactile term with equation 1's point-cloud pose error, also in mm^2). The
paper does not give its units; the weights only make sense if the tactile term is the
larger one (1e-4 discounts the wrench), which millimetres give (about 0.05 mm^2 against
1e-4 x 1 N^2) and metres would turn around (5e-8 m^2): `length_scale` is the choice.
The grasp-pose term a3 is the paper's 0 (its stiff impedance makes the robot's motion near
rigid): the models' grasp-pose correction is then neither trained nor applied, and the grasp
follows the robot action model. With `pose_weight` > 0 the term is the grasp pose's error in
mm^2 of position plus deg^2 of rotation (axis-angle), and the trained correction is applied.
After a pivoting membrane or linear model (models.READOUT_TASKS), its pose readout
(models.PoseReadout; ours) is fitted with the model frozen: on every observed state with a
recorded tool pose, current and next, the squared error of the readout's (cos 2a, sin 2a)
against the recorded tool angle a's (4 rad^2 for small errors of the axis). The dynamics
train exactly as without it.
Adam, lr 1e-3, betas (0.9, 0.999); the weights with the lowest validation loss are kept
(Lightning's ModelCheckpoint). Lightning runs the loops, the progress bar, the CSV logs
and, for users who have them, several GPUs (`devices`).
"""

from dataclasses import asdict, dataclass
import logging
import math
import warnings

from bubble_dynamics.models import axis_difference, make_model, Normalization, PoseReadout
from bubble_dynamics.models import State, TactileAutoencoder, tool_pose_loss
from bubble_dynamics.poses import tool_angles
from bubble_perception.se3_torch import pose6_to_matrix
import lightning as L
import torch
from torch.utils.data import DataLoader, TensorDataset

# Lightning's start-up chatter (accelerator lines, tips) hides our own progress lines
logging.getLogger('lightning.pytorch.utilities.rank_zero').setLevel(logging.WARNING)
logging.getLogger('lightning.pytorch.accelerators.cuda').setLevel(logging.WARNING)
for _message in ('.*in eval mode at the start of training.*', '.*LeafSpec.*',
                 '.*exists and is not empty.*', '.*does not have many workers.*'):
    warnings.filterwarnings('ignore', message=_message)

FIELDS = ('tactile', 'wrench', 'grasp_pose', 'tool_pose', 'action', 'next_tactile',
          'next_wrench', 'next_grasp_pose', 'next_tool_pose', 'tool')


@dataclass(frozen=True)
class TrainConfig:
    """Training settings: the paper's (loss weights, Adam) and ours (batch, epochs)."""

    tactile_weight: float = 1.0
    length_scale: float = 1e3  # lengths of the tactile and pose terms in mm
    wrench_weight: float = 1e-4
    # The grasp-pose correction's term, per mm^2 of position and deg^2 of rotation error;
    # 0 leaves the correction untrained and unapplied (the robot action model alone).
    pose_weight: float = 0.0
    lr: float = 1e-3
    betas: tuple = (0.9, 0.999)
    batch_size: int = 256
    autoencoder_epochs: int = 60
    dynamics_epochs: int = 100
    readout_epochs: int = 60
    seed: int = 0


def loader(transitions, batch_size, shuffle, seed=0):
    """Return a DataLoader of a `Transitions`' tensors in FIELDS order."""
    tensors = [getattr(transitions, name) for name in FIELDS]
    return DataLoader(TensorDataset(*tensors), batch_size=batch_size, shuffle=shuffle,
                      generator=torch.Generator().manual_seed(seed) if shuffle else None)


def batch_dict(batch):
    return dict(zip(FIELDS, batch))


class AutoencoderModule(L.LightningModule):
    """The tactile autoencoder's training: MSE of the reconstructed maps (mm^2)."""

    def __init__(self, normalization, config=TrainConfig()):
        super().__init__()
        self.autoencoder = TactileAutoencoder(normalization)
        self.config = config

    def _loss(self, batch):
        data = batch_dict(batch)
        maps = torch.cat([data['tactile'], data['next_tactile']])
        error = (self.autoencoder.decode(self.autoencoder.encode(maps)) - maps) ** 2
        return torch.mean(error) * self.config.length_scale ** 2

    def training_step(self, batch, index):
        loss = self._loss(batch)
        self.log('train_loss', loss, prog_bar=True, on_epoch=True, on_step=False)
        return loss

    def validation_step(self, batch, index):
        self.log('val_loss', self._loss(batch), prog_bar=True)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.config.lr, betas=self.config.betas)


def dynamics_losses(model, models, data, config=TrainConfig()):
    """Return {name: loss} of a model on a batch dict: the weighted total and its terms.

    `models` (T, P, 3): the tool models the batch's `tool` indices point into. The terms
    are in SI units (m^2, N^2, rad^2); the total weighs them as the module docstring says.
    """
    state = model.observe(data['tactile'], data['wrench'], data['grasp_pose'],
                          data['tool_pose'])
    z = model.embed_objects(models)
    z = z[data['tool']] if z is not None else None
    predicted = model.step(state, z, data['action'])
    grasp_error = predicted.grasp_pose - data['next_grasp_pose']
    terms = {'wrench': torch.mean((predicted.wrench - data['next_wrench']) ** 2),
             'grasp_position': torch.mean(grasp_error[:, :3] ** 2),
             'grasp_rotation': torch.mean(grasp_error[:, 3:] ** 2)}
    if model.uses_tool_pose:
        terms['tool_pose'] = tool_pose_loss(predicted.tool_pose, data['next_tool_pose'],
                                            models[data['tool']])
        first = terms['tool_pose']
    else:
        terms['tactile'] = torch.mean((model.decode(predicted) - data['next_tactile']) ** 2)
        first = terms['tactile']
    first = first * config.length_scale ** 2
    grasp = (terms['grasp_position'] * config.length_scale ** 2
             + terms['grasp_rotation'] * math.degrees(1.0) ** 2)
    terms['loss'] = (config.tactile_weight * first + config.wrench_weight * terms['wrench']
                     + config.pose_weight * grasp)
    return terms


class DynamicsModule(L.LightningModule):
    """One learned model's training on one task, the autoencoder frozen.

    `models` (T, P, 3): the tool models the batches' `tool` indices point into.
    """

    def __init__(self, kind, normalization, models, autoencoder=None, config=TrainConfig()):
        super().__init__()
        if autoencoder is not None:
            autoencoder.requires_grad_(False)
            autoencoder.eval()
        self.model = make_model(kind, autoencoder, normalization,
                                grasp_correction=config.pose_weight > 0)
        self.register_buffer('models', models)
        self.config = config

    def train(self, mode=True):
        super().train(mode)
        if self.model.autoencoder is not None:  # frozen: batch norm keeps its statistics
            self.model.autoencoder.eval()
        return self

    def losses(self, data):
        """Return {name: loss} of a batch dict: the weighted total and its terms."""
        return dynamics_losses(self.model, self.models, data, self.config)

    def training_step(self, batch, index):
        loss = self.losses(batch_dict(batch))['loss']
        self.log('train_loss', loss, prog_bar=True, on_epoch=True, on_step=False)
        return loss

    def validation_step(self, batch, index):
        terms = self.losses(batch_dict(batch))
        self.log('val_loss', terms['loss'], prog_bar=True)

    def configure_optimizers(self):
        params = [p for p in self.parameters() if p.requires_grad]
        return torch.optim.Adam(params, lr=self.config.lr, betas=self.config.betas)


def readout_losses(model, models, data):
    """Return {'readout': squared error, 'angle_error': (S,) rad} of a batch dict.

    The error of the readout's (cos 2a, sin 2a) and of its axis angle (models.PoseReadout),
    over the batch's S observed states, current and next, that have a recorded tool pose;
    the object embeddings of the frozen model's PointNet. `model` has a PoseReadout.
    """
    with torch.no_grad():
        z = model.embed_objects(models)[data['tool']]
    losses, errors = [], []
    for prefix in ('', 'next_'):
        pose = data[f'{prefix}tool_pose']
        known = ~torch.isnan(pose).any(-1)
        state = model.observe(data[f'{prefix}tactile'], data[f'{prefix}wrench'])
        state = State(state.wrench[known], None, state.embedding[known])
        angle = tool_angles(pose6_to_matrix(pose[known]))
        direction = model.read_out(state, z[known])
        losses.append(((direction - torch.stack([(2 * angle).cos(), (2 * angle).sin()], -1))
                       ** 2).sum(-1))
        errors.append(axis_difference(torch.atan2(direction[:, 1], direction[:, 0]) / 2
                                      - angle))
    loss, error = torch.cat(losses), torch.cat(errors).detach()
    if not len(loss):  # no tool pose recorded in this batch: nothing to fit
        return {'readout': torch.zeros((), requires_grad=True), 'angle_error': error}
    return {'readout': loss.mean(), 'angle_error': error}


class ReadoutModule(L.LightningModule):
    """A trained membrane or linear model's pose readout, fitted with the model frozen.

    `models` (T, P, 3): the tool models the batches' `tool` indices point into.
    """

    def __init__(self, model, models, config=TrainConfig()):
        super().__init__()
        model.requires_grad_(False)
        model.readout = PoseReadout()
        self.model, self.config = model, config
        self.register_buffer('models', models)

    def train(self, mode=True):
        super().train(mode)
        self.model.eval()  # frozen: batch norm keeps its statistics
        self.model.readout.train(mode)
        return self

    def training_step(self, batch, index):
        loss = readout_losses(self.model, self.models, batch_dict(batch))['readout']
        self.log('train_loss', loss, prog_bar=True, on_epoch=True, on_step=False)
        return loss

    def validation_step(self, batch, index):
        terms = readout_losses(self.model, self.models, batch_dict(batch))
        self.log('val_loss', terms['readout'], prog_bar=True)

    def configure_optimizers(self):
        return torch.optim.Adam(self.model.readout.parameters(), lr=self.config.lr,
                                betas=self.config.betas)


def fit(module, train, validation, epochs, out_dir, name, config, devices='auto',
        progress=True):
    """Train a module with Lightning; load and return its best-validation weights."""
    checkpoint = L.pytorch.callbacks.ModelCheckpoint(
        dirpath=out_dir / 'lightning', filename=name, monitor='val_loss', mode='min',
        save_top_k=1, enable_version_counter=False)
    trainer = L.Trainer(
        max_epochs=epochs, accelerator='auto', devices=devices, callbacks=[checkpoint],
        logger=L.pytorch.loggers.CSVLogger(out_dir / 'logs', name=name),
        enable_progress_bar=progress, enable_model_summary=False, log_every_n_steps=1,
        deterministic=True)
    trainer.fit(module, loader(train, config.batch_size, True, config.seed),
                loader(validation, config.batch_size, False))
    best = torch.load(checkpoint.best_model_path, map_location='cpu', weights_only=True)
    module.load_state_dict(best['state_dict'])
    return module


def evaluate(model, models, transitions, batch_size=1024):
    """Return a model's mean errors on transitions, by term (`dynamics_losses`).

    Tactile in m^2, wrench in N^2, and equation 1's pose error (m^2) for pose models.
    """
    model.eval()
    sums, count = {}, 0
    with torch.no_grad():
        for batch in loader(transitions, batch_size, False):
            data = batch_dict(batch)
            terms = dynamics_losses(model, models, data)
            for name, value in terms.items():
                sums[name] = sums.get(name, 0.0) + float(value) * len(data['action'])
            count += len(data['action'])
    return {name: value / count for name, value in sums.items()}


def evaluate_readout(model, models, transitions, batch_size=1024):
    """Return the pose readout's RMS angle error (deg) on transitions' observed states."""
    model.eval()
    with torch.no_grad():
        errors = torch.cat([readout_losses(model, models, batch_dict(batch))['angle_error']
                            for batch in loader(transitions, batch_size, False)])
    return math.degrees(float(errors.pow(2).mean().sqrt())) if len(errors) else float('nan')


def predicts_turns(model):
    """Return whether a model predicts the tool's turn in hand without ICP.

    Models with the tool pose in their state do, and those with a pose readout.
    """
    return model.uses_tool_pose or model.readout is not None


def evaluate_turns(model, models, transitions, batch_size=1024):
    """Return a model's one-step turns of the tool in hand against the recorded ones.

    {'turn_rms_deg': RMS error, 'turn_slope': the least-squares slope of the predicted
    turn on the recorded one (1: turns predicted at their size; below 1: shrunk toward
    none)} over the transitions with a recorded tool pose before and after; NaNs if none.
    Turns are about the grasp axis, within +-90 degrees: the readout gives the tool's axis.
    `model` predicts turns (`predicts_turns`).
    """
    model.eval()
    predicted, recorded = [], []
    with torch.no_grad():
        embeddings = model.embed_objects(models)
        for batch in loader(transitions, batch_size, False):
            data = batch_dict(batch)
            known = ~(data['tool_pose'].isnan().any(-1) | data['next_tool_pose'].isnan().any(-1))
            data = {k: v[known] for k, v in data.items()}
            z = embeddings[data['tool']] if embeddings is not None else None
            state = model.observe(data['tactile'], data['wrench'], data['grasp_pose'],
                                  data['tool_pose'])
            after = model.step(state, z, data['action'])
            before = tool_angles(pose6_to_matrix(data['tool_pose']))
            if model.uses_tool_pose:
                turn = axis_difference(tool_angles(pose6_to_matrix(after.tool_pose)) - before)
            else:
                turn = axis_difference(model.read_angle(after, z) - model.read_angle(state, z))
            predicted.append(turn)
            recorded.append(axis_difference(
                tool_angles(pose6_to_matrix(data['next_tool_pose'])) - before))
    predicted, recorded = torch.cat(predicted), torch.cat(recorded)
    if not len(recorded):
        return {'turn_rms_deg': float('nan'), 'turn_slope': float('nan')}
    return {'turn_rms_deg': math.degrees(float((predicted - recorded).pow(2).mean().sqrt())),
            'turn_slope': float((predicted * recorded).sum() / recorded.pow(2).sum())}


def config_dict(config):
    """Return a TrainConfig as plain values (for checkpoints)."""
    values = asdict(config)
    values['betas'] = list(values['betas'])
    return values


def fit_normalization(transitions):
    """Return the `Normalization` of a training set."""
    return Normalization.fit({name: getattr(transitions, name) for name in
                              ('tactile', 'wrench', 'grasp_pose', 'action', 'tool_pose')})
