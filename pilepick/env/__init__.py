"""The Gymnasium environment ``PilePick-v0`` and its scoring."""

from pilepick.env.pilepick_env import EnvConfig, PilePickEnv
from pilepick.env.scoring import EpisodeScores, PickJudgement, judge_pick

__all__ = ["EnvConfig", "PilePickEnv", "EpisodeScores", "PickJudgement", "judge_pick"]
