"""PhaseClock: one duration per phase, in order, measured where the work runs."""

import time

import pytest
import torch

from ahc.phase_clock import PhaseClock


def test_cpu_phases_are_timed_in_order():
    clock = PhaseClock("cpu")
    clock.start()
    clock.mark()
    time.sleep(0.02)
    clock.mark()
    d = clock.durations()
    assert len(d) == 2 and all(x >= 0 for x in d)
    assert d[1] >= 0.02 > d[0]


def test_mark_before_start_is_an_error():
    with pytest.raises(RuntimeError, match="before start"):
        PhaseClock("cpu").mark()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")
def test_cuda_phase_holds_its_gpu_work_not_the_next_phase_that_waits():
    """The host clock would book the queued matmuls to the phase that synchronises."""
    x = torch.randn(4096, 4096, device="cuda")
    clock = PhaseClock("cuda")
    torch.cuda.synchronize()
    clock.start()
    for _ in range(20):
        x = x @ x / 64.0
    clock.mark()
    x.sum().item()  # the wait
    clock.mark()
    busy, wait = clock.durations()
    assert busy > 10 * wait
