"""Typed hyperparameters of Deep ICAC, Deep CACLA and DDPG; defaults are the paper's (Sec. 3.1).

Every number the paper names is a field here. Values the paper leaves open (filter counts, the
learning-progress windows, the normalisation of r_int, ...) are fields too, with the choice
documented in docs/algorithm.md.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    model_validator,
)

Algo = Literal["icac", "cacla", "ddpg"]
Precision = Literal["fp32", "bf16", "auto"]  # auto: bf16 where the device has it natively
Device = Literal["cpu", "cuda", "auto"]  # auto: cuda when torch.cuda.is_available(), else cpu


class _Strict(BaseModel):
    """Base for config sections: unknown keys are errors, values are checked on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


class CAEConfig(_Strict):
    """Convolutional autoencoder (Sec. 2.2, 3.1): 3×3 convs, stride 1, zero padding, ReLU, no pool.

    Encoder: len(encoder_filters) convs → dense(phi_dim, ReLU) = φ. Decoder: dense → convs with
    decoder_filters → a last conv to the image channels. 3 + (3 + 1) = 7 convs, 2 dense layers.
    Fig. 1 (the filter counts) is lost; these counts are our choice.
    """

    encoder_filters: tuple[PositiveInt, ...] = (32, 64, 8)
    decoder_filters: tuple[PositiveInt, ...] = (64, 32, 32)
    phi_dim: PositiveInt = 16
    kernel_size: PositiveInt = 3
    # λ in λ·L_c + L_v; L_c is a mean over pixels. The paper gives no weight: with λ = 1 the value
    # loss alone shapes φ and reach never learned; 1000 was the best of 1, 1000, 6912 (docs)
    recon_weight: PositiveFloat = 1000.0
    # The decoder's sigmoid output before the first Adam step: "data_mean" sets the last conv's
    # bias to the logit of the first minibatch's mean pixel per channel, "default" keeps
    # PyTorch's init (≈ 0.5 grey). The paper is silent; fitting a bright background from 0.5
    # killed φ units in the first updates and delayed the target's encoding ~8× (docs/results.md)
    output_bias: Literal["data_mean", "default"] = "data_mean"
    # φ's activation for negative inputs: 0 is the paper's ReLU; a slope s > 0 makes it leaky
    # (max(x, s·x)). The first RL updates push most φ units below zero (reconstruction alone
    # far fewer); a ReLU unit there never comes back, and runs left with 2 of 16 learned nothing
    # (docs/results.md, "The twenty-seventh look")
    phi_negative_slope: float = Field(0.0, ge=0.0, lt=1.0)


class HeadsConfig(_Strict):
    """Value head (dense 20 ReLU → 1 linear) and actor (16 → 20 tanh → |A| tanh), Sec. 3.1."""

    critic_hidden: PositiveInt = 20
    actor_hidden: PositiveInt = 20
    # The actor's output layer at the start: None keeps PyTorch's default init, whose random
    # bias turns every image's first action the same way (up to 30° off q = 0 here); a bound b
    # draws its weights and bias uniform in ±b, so the first actions are ≈ q = 0 (as DDPG's
    # final_init). The paper is silent (docs/results.md, "The tenth look")
    actor_output_init: PositiveFloat | None = None


class OptimConfig(_Strict):
    """Adam learning rates, minibatch, discount and soft target update (Sec. 3.1)."""

    lr_critic: PositiveFloat = 1e-3  # CAE + critic: (ω, ω̃, θV)
    lr_actor: PositiveFloat = 1e-4  # θAC
    batch_size: PositiveInt = 64
    gamma: float = Field(0.99, ge=0.0, le=1.0)
    tau: float = Field(1e-3, gt=0.0, le=1.0)
    # The actor's rule (Eq. 4): "cacla" moves it toward a_t once for each sample with δ > 0 (the
    # paper); "cacla_var" (CACLA+Var, van Hasselt & Wiering 2007) weighs each such sample by
    # ⌈δ/√var_δ⌉, var_δ a running mean of δ² (step td_var_rate), so a δ within the critic's
    # noise counts once and a clear improvement several times (docs/results.md, sixth look)
    actor_rule: Literal["cacla", "cacla_var"] = "cacla"
    td_var_rate: float = Field(1e-3, gt=0.0, le=1.0)
    # The δ of the actor's test and weights (not the critic's): "total", δ of r (Eq. 11, the
    # paper); "extrinsic", δ minus the step's own annealed r_int, so a step is not a target for
    # the actor for its novelty alone (Deep ICAC only; docs/results.md, the twelfth look)
    actor_delta: Literal["total", "extrinsic"] = "total"
    # The start steps' transitions (exploration.uniform_updates) the actor learns from: "all"
    # with δ > 0 (as TD3's actor sees them); "rewarded", only those with r_ext > 0 (a success on
    # the sparse tasks), so a failed random action is never the actor's target; the critic
    # learns from all of them either way (docs/results.md, the fifteenth look)
    actor_start_steps: Literal["all", "rewarded"] = "all"


class ReplayConfig(_Strict):
    """Proportional prioritized replay (Schaul et al.), Sec. 3.1."""

    capacity: PositiveInt = 100_000
    alpha: float = Field(0.6, ge=0.0)
    beta0: float = Field(0.4, ge=0.0, le=1.0)
    beta_anneal_updates: PositiveInt = (
        100_000  # β goes linearly from beta0 to 1 over this many updates
    )
    priority_eps: PositiveFloat = 1e-6  # p_i = |δ_i| + ε


class RateLimiterConfig(_Strict):
    """Samples-per-insert limiter (Reverb's SampleToInsertRatio + MinSize).

    The learner owes updates_per_transition updates per transition plus updates_per_episode per
    episode. The defaults are the reach experiment: one update at the end of each episode,
    however early a success ended it (Sec. 3.2.1); 1.0 per transition and 0 per episode is
    Algorithm 1 (one update per step), the grasp and Dot presets.
    """

    updates_per_transition: float = Field(0.0, ge=0.0)
    updates_per_episode: float = Field(1.0, ge=0.0)
    min_size: PositiveInt = 64  # transitions in replay before the first update
    # Inserts wait while more updates than this are owed. 1: an episode is stored only when no
    # update is owed, Algorithm 1's act-store-train loop as far as N workers allow (16, the
    # default before 18 December 2026, let workers act ~20 updates behind; docs/results.md).
    max_owed_updates: PositiveFloat = 1.0

    @model_validator(mode="before")
    @classmethod
    def _older_config(cls, data: Any) -> Any:
        """A section naming only updates_per_transition owes none per episode: so a config.json
        written before updates_per_episode existed resumes with the ratio it ran at."""
        if isinstance(data, dict) and "updates_per_transition" in data:
            return {"updates_per_episode": 0.0, **data}
        return data

    @model_validator(mode="after")
    def _some_updates(self) -> RateLimiterConfig:
        if self.updates_per_transition == 0.0 and self.updates_per_episode == 0.0:
            raise ValueError(
                "updates_per_transition and updates_per_episode are both 0: the learner would "
                "never train; set one of them > 0"
            )
        return self


class ITMConfig(_Strict):
    """Instantaneous Topological Map (Jockusch & Ritter 1999), Sec. 2.3.1."""

    e_max: PositiveFloat = 6.0
    adapt_rate: float = Field(
        0.0, ge=0.0, le=1.0
    )  # original ITM winner adaptation; off in the paper
    remove_close_second: bool = False  # original ITM: drop n' closer than e_max/2; off in the paper


class IntrinsicConfig(_Strict):
    """Local predictors, learning progress (Eq. 9), r_int (Eq. 10) and its annealing (Eq. 11)."""

    predictor_hidden: PositiveInt = 20
    predictor_lr: PositiveFloat = 1e-3
    window_mu: PositiveInt = 10  # μ: predictions averaged in ⟨e⟩ (not given in the paper)
    lag_T: PositiveInt = 10  # T: lag between the two averages of Eq. 9 (not given in the paper)
    decay_D: PositiveFloat = 0.1
    # a factor on Eq. 11's r_int term: 1 in the paper; larger brings r_int toward the critic's
    # noise on sparse rewards (a variant: docs/results.md, the twelfth look)
    scale: PositiveFloat = 1.0
    # t of Eq. 11: Alg. 1's step t within the episode, or the transitions or episodes so far
    decay_unit: Literal["step", "transition", "episode"] = "step"


class ExplorationConfig(_Strict):
    """Gaussian exploration around the actor output, σ in joint degrees (Sec. 3.1).

    σ is sigma_deg throughout (the paper), or, with sigma_start_deg set, goes linearly from
    sigma_start_deg to sigma_deg over the policy's first sigma_anneal_updates learner updates.
    With uniform_updates > 0, a policy with fewer learner updates than that explores with
    actions drawn uniformly over the action box instead (TD3's start steps; 0 = the paper).
    With uniform_prob ε > 0, each exploring step after the start steps is uniform with
    probability ε (ε-uniform exploration throughout the run; 0 = the paper).
    """

    sigma_deg: PositiveFloat = 20.0
    sigma_start_deg: PositiveFloat | None = None
    sigma_anneal_updates: PositiveInt = 1000
    uniform_updates: NonNegativeInt = 0
    uniform_prob: float = Field(0.0, ge=0.0, le=1.0)


class AugmentConfig(_Strict):
    """Mirror augmentation of sampled minibatches (a variant; the paper has none).

    With mirror_prob p > 0 each sampled transition is, with probability p, replaced by its
    mirror image: both frames flipped along mirror_axis and the action's components multiplied
    by mirror_action_signs, the reward and done kept; from the learner's mirror_from_updates-th
    update on (0: from the first). Valid where the task is symmetric that way: on reach, image
    rows (up = +y) and the base's turn (docs/environments.md).
    """

    mirror_prob: float = Field(0.0, ge=0.0, le=1.0)
    mirror_from_updates: NonNegativeInt = 0
    mirror_axis: Literal["rows", "cols"] = "rows"
    mirror_action_signs: tuple[Literal[-1, 1], ...] = (-1, 1, 1)


class DDPGConfig(_Strict):
    """DDPG from pixels (Lillicrap et al. 2016): conv towers, 2 FC layers, action at Q's 2nd FC.

    Three 4×4 valid convs of 32 filters give ≈36.08 M weights per network at 84×84, next to the
    paper's Table 1 (36,077,399 actor / 36,077,585 critic).
    """

    conv_filters: tuple[PositiveInt, ...] = (32, 32, 32)
    conv_kernel: PositiveInt = 4
    fc_hidden: PositiveInt = 200
    lr_actor: PositiveFloat = 1e-4
    lr_critic: PositiveFloat = 1e-3
    critic_weight_decay: float = Field(1e-2, ge=0.0)
    final_init: PositiveFloat = 3e-4


class AgentConfig(_Strict):
    """Everything the learner and actor cores need; serialisable to JSON."""

    algo: Algo = "icac"
    seed: int = 0
    device: Device = "auto"  # learner networks' device; auto = cuda when available, else cpu
    precision: Precision = "fp32"  # learner updates: bf16 autocast, fp32, or auto
    channels_last: bool = True  # learner conv memory format: NHWC, 1.2-2.8x faster on CPU
    compile: bool = False  # torch.compile the update's forward passes (pays in long runs only)
    cae: CAEConfig = CAEConfig()
    heads: HeadsConfig = HeadsConfig()
    optim: OptimConfig = OptimConfig()
    replay: ReplayConfig = ReplayConfig()
    rate: RateLimiterConfig = RateLimiterConfig()
    itm: ITMConfig = ITMConfig()
    intrinsic: IntrinsicConfig = IntrinsicConfig()
    exploration: ExplorationConfig = ExplorationConfig()
    augment: AugmentConfig = AugmentConfig()
    ddpg: DDPGConfig = DDPGConfig()
