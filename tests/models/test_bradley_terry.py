import math

import numpy as np
import torch

from pbrl.models import bradley_terry as bt
from pbrl.models import rank_math


def test_prob_first_is_equation_2():
    # P(a > b) = 1 / (1 + exp(G_b - G_a)); G_a = 1, G_b = -1 -> 1 / (1 + e^-2) = 0.8807970779778823
    p = bt.prob_first(torch.tensor([1.0]), torch.tensor([-1.0]))
    assert abs(float(p) - 1 / (1 + math.exp(-2.0))) < 1e-7
    assert abs(float(p) - 0.8807970779778823) < 1e-7


def test_loss_against_hand_calculation():
    ga, gb = torch.tensor([1.0, 0.0, 2.0]), torch.tensor([-1.0, 0.0, 2.5])
    y = torch.tensor([1.0, 0.0, 0.5])
    # pair 1: -log(0.8808) = 0.126928; pair 2: d = 0, -log(0.5) = 0.693147;
    # pair 3 (tie): d = -0.5, -(0.5 log s(-0.5) + 0.5 log s(0.5)) = 0.5 (0.974077 + 0.474077) = 0.724077
    expected = (0.126928 + 0.693147 + 0.724077) / 3
    assert abs(float(bt.loss(ga, gb, y)) - expected) < 1e-5


def test_loss_is_stable_for_large_differences():
    loss = bt.loss(torch.tensor([1000.0]), torch.tensor([-1000.0]), torch.tensor([0.0]))
    assert torch.isfinite(loss) and abs(float(loss) - 2000.0) < 1e-3


def test_correct_handles_ties_and_even_odds():
    c = rank_math.correct(np.array([0.9, 0.9, 0.2, 0.5, 0.7]), np.array([1.0, 0.0, 0.0, 1.0, 0.5]))
    assert c[:4].tolist() == [1.0, 0.0, 1.0, 0.5]
    assert math.isnan(c[4])
