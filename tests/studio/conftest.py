"""Fixtures of the studio's tests: a small twisting bar and a studio serving it (no browser) with one
tab open (a fake client: a real viser client handle whose websocket nobody reads, ``tabhelpers``)."""

from __future__ import annotations

import pytest

from meshseq.datasets.twist_bar import twist_bar
from tabhelpers import fake_tab

from meshseq.studio.app import Studio


@pytest.fixture
def bar():
    return twist_bar(frames=6, cross_divisions=4, length_divisions=6).replace(name="bar")


@pytest.fixture
def studio(bar):
    st = Studio(bar, port=0).start()
    fake_tab(st)  # studio.view: that tab's widgets
    yield st
    st.stop()
