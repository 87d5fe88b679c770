# Copyright 2026 The adaptive_regulator developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Scale-out: local worker processes and a Dask cluster give the in-process results."""

from adaptive_regulator.batch import compiled as engine, two_link, workers
from adaptive_regulator.batch.simulate import simulate
from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.tools.lib import gain_search
from adaptive_regulator.tools.lib.gain_search import SearchSpec
from adaptive_regulator.tools.lib.scenario import load_scenario
import distributed
import numpy as np
import pytest


@pytest.fixture(scope='module')
def paper():
    setup = load_scenario('config/paper_two_link.yaml')
    config = setup.config.with_setpoint(two_link.SETPOINT)
    draw, _ = two_link.draw(config, setup.plant.link_masses, 10, np.random.default_rng(4))
    engine.warm_up()
    return config, draw, setup.dt


def _search(config, draw, dt, executor):
    records = []
    gains, _ = gain_search.search(SearchSpec(config, [draw], dt, 1.5, 4, 9, stages=2),
                                  records.append, executor=executor)
    return gains, [(r['trial'], r.get('value'), r.get('plants')) for r in records]


def test_split_covers_every_plant_once():
    for count, parts in ((10, 3), (3, 8), (1, 1), (64, 2)):
        slices = workers.split(count, parts)
        assert np.array_equal(np.concatenate([np.arange(count)[s] for s in slices]),
                              np.arange(count))
        assert len(slices) == min(parts, count)


def test_local_workers_and_a_dask_cluster_equal_the_in_process_run(paper):
    config, draw, dt = paper
    reference = simulate(config, draw, dt, 1501)
    in_process = _search(config, draw, dt, None)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        places = [workers.pool(None, 2), workers.pool(cluster.scheduler_address)]
        for place in places:
            with place as executor:
                out = simulate(config, draw, dt, 1501, executor=executor)
                for name in ('final', 'last_above', 'peak', 'finite'):
                    np.testing.assert_array_equal(getattr(out, name), getattr(reference, name))
                np.testing.assert_array_equal(out.estimates.phi_hat, reference.estimates.phi_hat)
                gains, records = _search(config, draw, dt, executor)
                assert records == in_process[1]
                for name in gain_search.GAINS:
                    np.testing.assert_array_equal(gains[name], in_process[0][name])


def test_an_unreachable_scheduler_is_one_clear_error(monkeypatch):
    monkeypatch.setattr(workers, 'CONNECT_TIMEOUT', 1.0)
    with pytest.raises(ConfigError, match='cannot reach the Dask scheduler at '
                       'tcp://127.0.0.1:9.*dask worker ADDRESS --nthreads 1'):
        with workers.pool('tcp://127.0.0.1:9'):
            pass
