"""The Gymnasium env of the paper's MDP: state (observation), reward, the env, rendering."""

from skytwin.env.lawn import LawnEnv
from skytwin.env.observation import ObservationBuilder
from skytwin.env.reward import reward_terms, shaped

__all__ = ["LawnEnv", "ObservationBuilder", "reward_terms", "shaped"]
