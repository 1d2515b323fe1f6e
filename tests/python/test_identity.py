"""The module is the library the CLI runs: the same frames give the same maps and meshes."""
import json

import numpy as np
import pytest

import geosem
from conftest import cli

CAMS = [0, 2, 4, 6, 8]


def fuse_in_python(seq, frames=None, **options):
    m = geosem.Mapper(**options)
    for i in frames if frames is not None else range(len(seq)):
        for cam in CAMS:  # geosem fuse's order: rig position, then camera
            f = seq.frame(cam, i)
            m.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
    return m


def assert_same_mesh(mesh, ply, tol=1e-6):
    v, f, l = mesh
    assert v.shape == ply["vertices"].shape and f.shape == ply["faces"].shape
    assert np.abs(v - ply["vertices"]).max() <= tol
    assert (f == ply["faces"]).all()
    assert (l == ply["vertex_labels"]).all()


def map_crc(path):
    out = cli("map", "info", "--map", path).stdout
    line = next(s for s in out.splitlines() if "CRC-32" in s)
    return int(line.split()[-1], 16)


def test_python_loop_equals_geosem_fuse(sequence, fused):
    seq = geosem.Sequence(str(sequence))
    m = fuse_in_python(seq)
    mesh = m.mesh()
    assert mesh[1].shape[0] > 1000
    assert_same_mesh(mesh, geosem.read_ply(str(fused / "mesh.ply")))
    # The map itself, voxel for voxel.
    assert m.info()["voxel_data_crc32"] == map_crc(fused / "map.gstsdf")


def test_saved_map_is_read_by_the_cli_and_continues_exactly(sequence, fused, tmp_path):
    seq = geosem.Sequence(str(sequence))
    part = fuse_in_python(seq, frames=[0, 1])
    part.save(str(tmp_path / "part.gstsdf"))
    cont = geosem.Mapper.load(str(tmp_path / "part.gstsdf"))
    info = cont.info()
    assert info["voxel_size"] == pytest.approx(0.03) and info["provenance"][0]["inputs"] == 10
    for cam in CAMS:
        f = seq.frame(cam, 2)
        cont.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
    cont.save(str(tmp_path / "all.gstsdf"))
    assert map_crc(tmp_path / "all.gstsdf") == map_crc(fused / "map.gstsdf")
    assert_same_mesh(cont.mesh(), geosem.read_ply(str(fused / "mesh.ply")))
    # The CLI continues a map the module wrote, and re-meshes it as the module does.
    cli("map", "mesh", "--map", tmp_path / "all.gstsdf", "--min-weight", 2, "--out", tmp_path / "cli.ply")
    assert_same_mesh(cont.mesh(), geosem.read_ply(str(tmp_path / "cli.ply")))


def test_one_hot_scores_fuse_as_labels(sequence):
    seq = geosem.Sequence(str(sequence))
    by_labels = fuse_in_python(seq, frames=[0])
    by_scores = geosem.Mapper()
    ids = list(by_scores.info()["classes"])  # channel c = class ids[c]
    for cam in CAMS:
        f = seq.frame(cam, 0)
        lab = np.where(f.labels > 9, 9, f.labels)
        scores = np.zeros(lab.shape + (len(ids),), np.float32)
        for c, cid in enumerate(ids):
            scores[..., c] = lab == cid
        by_scores.integrate(f.depth, f.K, f.cam_from_world, scores=scores)
    a, b = by_labels.mesh(), by_scores.mesh()
    assert a[0].shape == b[0].shape and (a[2] == b[2]).all()


def test_pipeline_equals_geosem_run(sequence, ran):
    seq = geosem.Sequence(str(sequence))
    p = geosem.Pipeline(min_weight=2)
    for i in range(len(seq)):
        for pair in range(5):
            left, right = seq.frame(2 * pair, i), seq.frame(2 * pair + 1, i)
            baseline = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
            r = p.process(left.rgb, right.rgb, left.K, baseline, left.cam_from_world)
            assert r["fused_depth"].shape == (120, 160) and r["labels"].dtype == np.uint8
    assert_same_mesh(p.mesh(), geosem.read_ply(str(ran / "mesh.ply")))
    assert p.info()["frames"] == 15


def test_pipeline_gt_sources_with_the_right_pose(sequence, work):
    out = work / "run_sgbm"
    cli("run", "--sequence", sequence, "--depth", "sgbm", "--labels", "gt", "--pairs", "0,1", "--min-weight", 2,
        "--no-eval", "--out", out, "--quiet")
    seq = geosem.Sequence(str(sequence))
    p = geosem.Pipeline(depth="sgbm", labels="gt", min_weight=2)
    for i in range(len(seq)):
        for pair in (0, 1):
            left, right = seq.frame(2 * pair, i), seq.frame(2 * pair + 1, i)
            p.process(left.rgb, right.rgb, left.K, 0.0, left.cam_from_world, right_cam_from_world=right.cam_from_world,
                      gt_depth=left.depth, gt_labels=left.labels)
    assert_same_mesh(p.mesh(), geosem.read_ply(str(out / "mesh.ply")))


def test_stereo_equals_the_runs_raw_depth(sequence, ran):
    seq = geosem.Sequence(str(sequence))
    saved = sorted((ran / "frames").rglob("*_raw_dmap.bin"))
    assert saved
    for path in saved:
        cam, frame = int(path.parent.name.split("_")[1]), int(path.name.split("_f")[1][:5])
        i = seq.frame_numbers.index(frame)
        left, right = seq.frame(cam, i), seq.frame(cam + 1, i)
        b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
        d = geosem.stereo(left.rgb, right.rgb, left.K, b)
        assert np.array_equal(d, geosem.read_dmap(str(path), 160, 120))


@pytest.mark.skipif(not geosem.HAVE_NETWORK, reason="built without LibTorch")
def test_stereo_defaults_are_the_default_models_sgbm_variant(sequence):
    seq = geosem.Sequence(str(sequence))
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
    net = geosem.Predictor()
    settings = net.stereo_settings
    assert settings["sgbm_mode"] in ("sgbm", "hh", "3way", "hh4") and isinstance(settings["gray"], bool)
    d = geosem.stereo(left.rgb, right.rgb, left.K, b)
    assert np.array_equal(d, geosem.stereo(left.rgb, right.rgb, left.K, b, **settings))
    # Another variant is another depth map (the variants really reach OpenCV).
    other = "sgbm" if settings["sgbm_mode"] != "sgbm" else "3way"
    assert not np.array_equal(d, geosem.stereo(left.rgb, right.rgb, left.K, b, sgbm_mode=other))
    assert not np.array_equal(d, geosem.stereo(left.rgb, right.rgb, left.K, b, gray=not settings["gray"]))
    with pytest.raises(Exception, match="fast"):
        geosem.stereo(left.rgb, right.rgb, left.K, b, sgbm_mode="fast")


@pytest.mark.skipif(not geosem.HAVE_NETWORK, reason="built without LibTorch")
def test_predictor_equals_geosem_infer(sequence, work):
    out = work / "infer"
    cli("infer", "--sequence", sequence, "--cams", 0, "--out", out, "--quiet")
    seq = geosem.Sequence(str(sequence))
    net = geosem.Predictor()
    assert net.classes[0] == "Grass" and len(net.classes) == len(net.class_ids)
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
    depth, probs = net.predict(left.rgb, geosem.stereo(left.rgb, right.rgb, left.K, b))
    assert probs.shape == (120, 160, len(net.classes)) and np.allclose(probs.sum(axis=2), 1, atol=1e-4)
    name = f"vcam_0_f{seq.frame_numbers[0]:05d}"
    assert np.array_equal(depth, geosem.read_dmap(str(out / "vcam_0" / f"{name}_dmap.bin"), 160, 120))


def test_eval_mesh_equals_geosem_eval_mesh(sequence, fused):
    gt = geosem.read_ply(str(sequence.parent / "model_10mm_0005.ply"))
    mesh = geosem.read_ply(str(fused / "mesh.ply"))
    cli("eval", "mesh", "--mesh", fused / "mesh.ply", "--gt", sequence.parent / "model_10mm_0005.ply", "--json",
        fused.parent / "eval.json", "--quiet")
    ref = json.loads((fused.parent / "eval.json").read_text())
    r = geosem.eval_mesh(mesh["vertices"], mesh["faces"], mesh["vertex_labels"], gt["vertices"], gt["vertex_labels"])
    assert r["table4"] == ref["table4"]
    assert r["table5"] == ref["table5"]
    assert r["rdms"]["accuracy_m"] == ref["rdms"]["accuracy_m"]


@pytest.mark.skipif(not geosem.HAVE_NETWORK, reason="built without LibTorch")
def test_predictor_uncertainty_equals_geosem_infer_and_flags_stereo_holes(sequence, work):
    out = work / "infer_unc"
    # --scores: the Predictor computes the class probabilities too, and takes the confidence as their
    # maximum (without them infer takes it from the logits: equal to rounding, not bit for bit).
    cli("infer", "--sequence", sequence, "--cams", 0, "--uncertainty", "--scores", "--out", out, "--quiet")
    seq = geosem.Sequence(str(sequence))
    net = geosem.Predictor(uncertainty=True)
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
    raw = geosem.stereo(left.rgb, right.rgb, left.K, b)
    depth, probs, sigma, conf = net.predict(left.rgb, raw)
    name = f"vcam_0_f{seq.frame_numbers[0]:05d}"
    assert np.array_equal(sigma, geosem.read_dmap(str(out / "vcam_0" / f"{name}_dsigma.bin"), 160, 120))
    assert np.array_equal(conf, geosem.read_dmap(str(out / "vcam_0" / f"{name}_sconf.bin"), 160, 120))
    assert np.all(sigma > 0) and np.all(np.isfinite(sigma))
    assert np.allclose(conf, probs.max(axis=2), atol=1e-5)
    # Where stereo gave no depth the network fills in, and says it is less sure there.
    holes = ~(raw > 0)
    assert holes.any() and (~holes).any()
    assert np.median(sigma[holes] / depth[holes]) > np.median(sigma[~holes] / depth[~holes])


@pytest.mark.skipif(not geosem.HAVE_NETWORK, reason="built without LibTorch")
def test_mapper_uncertainty_weighting_equals_geosem_fuse(sequence, work, tmp_path):
    """Mapper(weighting="constant,uncertainty-depth") with the network's depth_sigma arrays fuses
    what geosem fuse --weighting constant,uncertainty-depth fuses from the _dsigma.bin files, voxel
    for voxel; the map records the weighting; a missing or non-finite sigma is a ValueError."""
    inf = work / "infer_unc_all"
    cli("infer", "--sequence", sequence, "--uncertainty", "--out", inf, "--quiet")
    out = tmp_path / "fuse_unc"
    cli("fuse", "--sequence", sequence, "--depth", inf, "--labels", "gt", "--weighting", "constant,uncertainty-depth",
        "--sigma-ref", 0.02, "--min-weight", 1, "--out", out, "--quiet")
    seq = geosem.Sequence(str(sequence))
    m = geosem.Mapper(weighting="constant,uncertainty-depth", sigma_ref=0.02, min_weight=1)
    plain = geosem.Mapper(min_weight=1)
    for i in range(len(seq)):
        for cam in CAMS:
            f = seq.frame(cam, i)
            name = f"vcam_{cam}_f{seq.frame_numbers[i]:05d}"
            depth = geosem.read_dmap(str(inf / f"vcam_{cam}" / f"{name}_dmap.bin"), 160, 120)
            sigma = geosem.read_dmap(str(inf / f"vcam_{cam}" / f"{name}_dsigma.bin"), 160, 120)
            m.integrate(depth, f.K, f.cam_from_world, labels=f.labels, depth_sigma=sigma)
            plain.integrate(depth, f.K, f.cam_from_world, labels=f.labels)
    assert m.info()["voxel_data_crc32"] == map_crc(out / "map.gstsdf")
    assert plain.info()["voxel_data_crc32"] != m.info()["voxel_data_crc32"]  # the weights did something
    # The evidence filter's view rule follows the weighting (auto), as in geosem fuse and run.
    assert (m.info()["evidence_views"], m.info()["evidence_views_bonus"]) == (8, 0.5)
    assert (plain.info()["evidence_views"], plain.info()["evidence_views_bonus"]) == (0, 0.0)
    meta_fuse = json.loads(cli("map", "info", "--map", out / "map.gstsdf", "--json").stdout)
    assert (meta_fuse["evidence_views"], meta_fuse["evidence_views_bonus"]) == (8, 0.5)
    assert_same_mesh(m.mesh(), geosem.read_ply(str(out / "mesh.ply")))
    m.save(str(tmp_path / "m.gstsdf"))
    entry = geosem.Mapper.load(str(tmp_path / "m.gstsdf")).info()["provenance"][-1]
    assert entry["uncertainty_weighting"] == "uncertainty-depth" and entry["sigma_ref_m"] == pytest.approx(0.02)
    meta = json.loads(cli("map", "info", "--map", out / "map.gstsdf", "--json").stdout)
    # Bad uncertainty input: named, never fused.
    f = seq.frame(0, 0)
    before = m.info()["voxel_data_crc32"]
    with pytest.raises(ValueError, match="depth uncertainty"):
        m.integrate(depth, f.K, f.cam_from_world)  # the weighting needs depth_sigma
    bad = sigma.copy()
    bad[5, 7] = np.nan
    with pytest.raises(ValueError, match="NaN|finite"):
        m.integrate(depth, f.K, f.cam_from_world, depth_sigma=bad)
    with pytest.raises(ValueError, match="depth_sigma"):
        m.integrate(depth, f.K, f.cam_from_world, depth_sigma=sigma[:, :100])
    with pytest.raises(ValueError, match="does not use it"):
        plain.integrate(depth, f.K, f.cam_from_world, depth_sigma=sigma)
    assert m.info()["voxel_data_crc32"] == before
    assert "uncertainty-depth" in json.dumps(meta)


def test_int8_predictor_equals_geosem_infer_int8_and_stays_near_float(sequence, work):
    # The int8 version beside the default model (scripts/quantize_model.py): the Predictor and
    # `geosem infer --int8` run the same code, and it stays near the float network.
    out = work / "infer_int8"
    cli("infer", "--sequence", sequence, "--cams", 0, "--out", out, "--quiet", "--int8")
    seq = geosem.Sequence(str(sequence))
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
    raw = geosem.stereo(left.rgb, right.rgb, left.K, b)
    q, f = geosem.Predictor(int8=True), geosem.Predictor()
    assert q.int8 and not f.int8
    dq, pq = q.predict(left.rgb, raw)
    df, pf = f.predict(left.rgb, raw)
    name = f"vcam_0_f{seq.frame_numbers[0]:05d}"
    assert np.array_equal(dq, geosem.read_dmap(str(out / "vcam_0" / f"{name}_dmap.bin"), 160, 120))
    assert np.mean(pq.argmax(axis=2) == pf.argmax(axis=2)) > 0.97
    assert np.mean(np.abs(np.log(dq / df))) < 0.03
    assert not np.array_equal(dq, df)  # it is another network


def test_network_inputs_are_what_the_network_sees(sequence):
    seq = geosem.Sequence(str(sequence))
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
    raw = geosem.stereo(left.rgb, right.rgb, left.K, b)
    net = geosem.Predictor()
    w, h = net.config["work_width"], net.config["work_height"]
    rgb, depth = net.network_inputs(left.rgb, raw)
    assert rgb.shape == (3, h, w) and depth.shape == (2, h, w) and rgb.dtype == np.float32
    # ImageNet-normalised colour; the second depth plane is the validity mask, set where the
    # area-averaged stereo is valid (as much of the image as stereo covers); the first is
    # ln(3 m / z) of the (filled) raw depth, so its depths lie in the raw depth's range.
    assert -2.2 < rgb.min() and rgb.max() < 2.7
    assert set(np.unique(depth[1])) <= {0.0, 1.0} and abs(depth[1].mean() - (raw > 0).mean()) < 0.1
    z = 3.0 * np.exp(-depth[0][depth[1] > 0])
    assert raw[raw > 0].min() * 0.999 <= z.min() and z.max() <= raw.max() * 1.001
    _, none = net.network_inputs(left.rgb)  # no raw depth: nothing valid
    assert none.shape == (2, h, w) and not none[1].any()
    with pytest.raises(ValueError):
        net.network_inputs(left.rgb, raw[:10])


def test_stereo_pad_left_fills_the_left_border(sequence, work):
    # SGBM leaves its first 64 columns without depth; pad_left matches them too, and `geosem infer
    # --sgbm-pad-left` feeds the network the same raw depth.
    seq = geosem.Sequence(str(sequence))
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    b = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
    plain = geosem.stereo(left.rgb, right.rgb, left.K, b)
    padded = geosem.stereo(left.rgb, right.rgb, left.K, b, pad_left=True)
    assert not (plain[:, :64] > 0).any()
    assert (padded[:, :64] > 0).mean() > 0.3
    # Where both have a depth beyond the band, they agree (the padding changes little there).
    both = (plain > 0) & (padded > 0)
    both[:, :64] = False
    assert np.median(np.abs(plain[both] / padded[both] - 1)) < 1e-3
    out = work / "infer_pad"
    cli("infer", "--sequence", sequence, "--cams", 0, "--out", out, "--quiet", "--sgbm-pad-left")
    depth, _ = geosem.Predictor().predict(left.rgb, padded)
    name = f"vcam_0_f{seq.frame_numbers[0]:05d}"
    assert np.array_equal(depth, geosem.read_dmap(str(out / "vcam_0" / f"{name}_dmap.bin"), 160, 120))
