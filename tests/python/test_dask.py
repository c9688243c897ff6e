"""sospnp.dask on a real dask.distributed LocalCluster (2 worker processes on localhost)."""

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
dd = pytest.importorskip("dask.dataframe")
db = pytest.importorskip("dask.bag")
distributed = pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

import oracles as O  # noqa: E402
import sospnp  # noqa: E402
import sospnp.dask as sdask  # noqa: E402


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _frame(seed=5, m=40):
    rng = np.random.default_rng(seed)
    rows, insts = [], []
    for i in range(m):
        d = O.make_instance(rng, ("ordinary", "planar")[i % 2], int(rng.integers(5, 30)), 1.0)
        insts.append(d)
        rows.append(
            pd.DataFrame(
                {
                    "problem": i,
                    "X": d["points3d"][:, 0],
                    "Y": d["points3d"][:, 1],
                    "Z": d["points3d"][:, 2],
                    "u": d["points2d"][:, 0],
                    "v": d["points2d"][:, 1],
                }
            )
        )
    df = pd.concat(rows, ignore_index=True).sample(frac=1.0, random_state=1)  # rows shuffled
    return df, insts


def test_dataframe_on_local_cluster_equals_serial(client):
    df, insts = _frame()
    K = insts[0]["K"]
    ddf = dd.from_pandas(df, npartitions=4)
    out = sdask.solve_dataframe(ddf, K=K).compute()  # in problem order, indexed by problem
    assert out.index.name == "problem" and list(out.index) == list(range(len(insts)))
    for i, d in enumerate(insts):
        single = sospnp.solve_pnp(d["points3d"], d["points2d"], K)
        R = (
            out.loc[i, [f"R{a}{b}" for a in range(3) for b in range(3)]]
            .to_numpy(float)
            .reshape(3, 3)
        )
        assert np.allclose(R, single.R, atol=1e-12, rtol=0)
        assert out.loc[i, "cost"] == pytest.approx(single.cost, rel=1e-12, abs=1e-300)
        assert out.loc[i, "status"] == single.status


def test_bag_on_local_cluster_equals_serial(client):
    _, insts = _frame(seed=6, m=20)
    bag = db.from_sequence(
        [{"points3d": d["points3d"], "points2d": d["points2d"], "K": d["K"]} for d in insts],
        npartitions=3,
    )
    out = sdask.solve_bag(bag).compute()
    assert len(out) == len(insts)
    for d, r in zip(insts, out):
        single = sospnp.solve_pnp(d["points3d"], d["points2d"], d["K"])
        assert np.array_equal(r["R"], single.R) and r["certified"] == single.certified


def test_to_parquet_roundtrip_and_meta_dtypes(client, tmp_path):
    """poses.to_parquet failed (ArrowInvalid on the meta's object placeholder for status): the
    meta now has the dtypes every partition has, and Parquet round-trips."""
    df, insts = _frame(seed=7, m=12)
    K = insts[0]["K"]
    poses = sdask.solve_dataframe(dd.from_pandas(df, npartitions=3), K=K)
    computed = poses.compute()
    assert dict(poses._meta.dtypes) == dict(computed.dtypes)
    assert poses._meta.index.dtype == computed.index.dtype
    poses.to_parquet(str(tmp_path / "poses"))
    names = pq.read_schema(next((tmp_path / "poses").glob("*.parquet"))).names
    assert "__null_dask_index__" not in names and names.count("problem") == 1, names
    back = dd.read_parquet(str(tmp_path / "poses")).compute()
    assert back.index.name == "problem" and list(back.index) == list(range(len(insts)))
    for i, d in enumerate(insts):
        single = sospnp.solve_pnp(d["points3d"], d["points2d"], K)
        assert back.loc[i, "status"] == single.status
        assert back.loc[i, "cost"] == pytest.approx(single.cost, rel=1e-12, abs=1e-300)
        assert bool(back.loc[i, "certified"]) == single.certified


def test_dataframe_keeps_problem_order_with_ids_that_are_not_a_range(client):
    """After the shuffle the rows came out in hash order; ids need not be 0..m-1."""
    df, insts = _frame(seed=8, m=15)
    df["problem"] = 1000 - 7 * df["problem"]  # descending, sparse ids
    out = sdask.solve_dataframe(dd.from_pandas(df, npartitions=4), K=insts[0]["K"]).compute()
    ids = sorted(1000 - 7 * i for i in range(15))
    assert list(out.index) == ids
    for i, d in enumerate(insts):
        single = sospnp.solve_pnp(d["points3d"], d["points2d"], insts[0]["K"])
        assert out.loc[1000 - 7 * i, "cost"] == pytest.approx(single.cost, rel=1e-12, abs=1e-300)


def test_bag_names_the_missing_key_and_mixes_kinds(client):
    _, insts = _frame(seed=9, m=4)
    d = insts[0]
    bag = db.from_sequence([{"points3d": d["points3d"], "points2d": d["points2d"]}], npartitions=1)
    with pytest.raises(ValueError, match=r"'K'.*camera matrix"):
        sdask.solve_bag(bag).compute()
    mixed = [
        {"points3d": e["points3d"], "bearings": e["bearings"]}
        if i % 2
        else {"points3d": e["points3d"], "points2d": e["points2d"], "K": e["K"]}
        for i, e in enumerate(insts)
    ]
    out = sdask.solve_bag(db.from_sequence(mixed, npartitions=1)).compute()
    for e, p, r in zip(insts, mixed, out):
        single = (
            sospnp.solve_pnp(e["points3d"], bearings=e["bearings"])
            if "bearings" in p
            else sospnp.solve_pnp(e["points3d"], e["points2d"], e["K"])
        )
        assert np.array_equal(r["R"], single.R) and r["status"] == single.status
