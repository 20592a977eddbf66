import copy

import pytest
import yaml

from semstruct.config import ParamsError, chapter_params, load_params_file, validate_params


@pytest.fixture()
def raw(repo_root):
    return yaml.safe_load((repo_root / "params.yaml").read_text())


def test_repository_params_are_valid(raw):
    assert validate_params(raw) == raw["profile"]


def test_profile_overrides_are_merged_over_the_section(raw):
    profile, params = chapter_params(raw, "ch7_wireframes", "smoke")
    assert profile == "smoke"
    smoke = raw["profiles"]["smoke"]["ch7_wireframes"]
    for key, value in smoke.items():
        assert params[key] == value
    untouched = set(raw["ch7_wireframes"]) - set(smoke)
    for key in untouched:
        assert params[key] == raw["ch7_wireframes"][key]


def test_default_profile_keeps_the_section(raw):
    _, params = chapter_params(raw, "ch7_wireframes", "default")
    assert params == {**params, **raw["ch7_wireframes"]}


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda r: r["ch7_wireframes"].update(n_bildings=3), "ch7_wireframes.n_bildings = 3: unknown key; allowed keys:"),
        (lambda r: r["ch7_wireframes"].update(n_buildings="many"), "ch7_wireframes.n_buildings = 'many': Input should be a valid integer"),
        (lambda r: r["ch7_wireframes"].update(n_buildings=1), "ch7_wireframes.n_buildings = 1: Input should be greater than or equal to 2"),
        (lambda r: r["ch7_wireframes"].update(severities=[0.5, 1.5]), "ch7_wireframes.severities[1] = 1.5: Input should be less than or equal to 1"),
        (lambda r: r["profiles"]["smoke"]["ch7_wireframes"].update(bt_reg=-0.1), "profiles.smoke.ch7_wireframes.bt_reg = -0.1: Input should be greater than or equal to 0"),
        (lambda r: r.update(profile="fast"), "profile = 'fast': must be one of smoke, default, paper"),
        (lambda r: r.update(ch9_unknown={}), "ch9_unknown = {}: unknown top-level key"),
        (lambda r: r["profiles"].update(huge={}), "profiles.huge: unknown profile"),
        (lambda r: r["ch7_wireframes"].update(iou_method="exact"), "ch7_wireframes.iou_method = 'exact': Input should be 'points', 'voxel' or 'mesh'"),
        (lambda r: r["ch7_wireframes"].update(rankings_csv="no/such/file.csv"), "ch7_wireframes.rankings_csv = 'no/such/file.csv': Value error, file not found: no/such/file.csv"),
        (lambda r: r["ch7_wireframes"].update(wireframes_dir="."), "ch7_wireframes: Value error, wireframes_dir is set without rankings_csv"),
        (lambda r: r["ch2_uniplane"].update(mnasnet_weights="no/mnasnet.pth"), "ch2_uniplane.mnasnet_weights = 'no/mnasnet.pth': Value error, file not found: no/mnasnet.pth"),
        (lambda r: r["ch2_uniplane"].update(plane_params="mlp"), "ch2_uniplane.plane_params = 'mlp': Input should be 'query', 'voxels' or 'fit'"),
        (lambda r: r["ch2_uniplane"].update(trunk_width=30), "ch2_uniplane.trunk_width = 30: Input should be a multiple of 4"),
        (lambda r: r["ch3_planarnerf"].update(similarity="cosine"), "ch3_planarnerf.similarity = 'cosine': Input should be 'raw', 'corrected' or 'points_to_plane'"),
        (lambda r: r["ch3_planarnerf"].update(psi=1.5), "ch3_planarnerf.psi = 1.5: Input should be less than or equal to 1"),
        (lambda r: r["ch3_planarnerf"]["ablation_fitter"].update(delta=[1.0]), "unknown fitter parameters ['delta']; allowed: ['n_min', 'epsilon', 'epsilon_cluster', 'tau_n', 'p_hat']"),
        (lambda r: r["ch3_planarnerf"].update(ablation_tau_dist=[0.1, -0.2]), "ch3_planarnerf.ablation_tau_dist[1] = -0.2: Input should be greater than 0"),
        (lambda r: r["ch4_orientdream"].update(t3d_prompts=9), "ch4_orientdream: Value error, t3d_prompts = 9 exceeds n_prompts = 8"),
        (lambda r: r["ch5_ea3d"].update(scenes=["table:vase"]), "ch5_ea3d.scenes[0] = 'table:vase': String should match pattern"),
        (lambda r: r["ch5_ea3d"].update(scenes=["leaf:hat"]), "ch5_ea3d.scenes = ['leaf:hat']: Value error, scene 'leaf:hat': items must be distinct and among"),
        (lambda r: r["ch5_ea3d"].update(prompt="click"), "ch5_ea3d.prompt = 'click': Input should be 'text', 'point' or 'box'"),
        (lambda r: r["ch5_ea3d"].update(sam_checkpoint="no/sam_vit_b.pth"), "ch5_ea3d.sam_checkpoint = 'no/sam_vit_b.pth': Value error, file not found: no/sam_vit_b.pth"),
        (lambda r: r["ch5_ea3d"].update(occupancy_threshold=1.0), "ch5_ea3d.occupancy_threshold = 1.0: Input should be less than 1"),
    ],
)
def test_bad_values_name_key_value_and_allowed(raw, mutate, expected):
    bad = copy.deepcopy(raw)
    mutate(bad)
    with pytest.raises(ParamsError) as err:
        validate_params(bad)
    assert expected in str(err.value)


def test_bad_value_in_an_inactive_profile_is_caught(raw):
    bad = copy.deepcopy(raw)
    bad["profile"] = "default"
    bad["profiles"]["paper"]["ch7_wireframes"]["n_raters"] = 0
    with pytest.raises(ParamsError, match=r"profiles\.paper\.ch7_wireframes\.n_raters = 0"):
        chapter_params(bad, "ch7_wireframes")


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ParamsError, match="parameter file not found"):
        load_params_file(tmp_path / "params.yaml")
    (tmp_path / "params.yaml").write_text("- a\n- b\n")
    with pytest.raises(ParamsError, match="must be a mapping"):
        load_params_file(tmp_path / "params.yaml")


# --- runtime --------------------------------------------------------------------------


def test_runtime_defaults_resolve_on_this_machine(raw):
    import torch

    from semstruct.config import runtime_params

    values = runtime_params(raw, "default")
    assert values == {"device": "cuda" if torch.cuda.is_available() else "cpu", "precision": "32", "threads": "auto",
                      "checkpoint_every_s": 120.0}
    assert runtime_params(raw, "paper")["precision"] == "bf16-mixed"


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda r: r["runtime"].update(device="gpu"), "runtime.device = 'gpu': String should match pattern"),
        (lambda r: r["runtime"].update(precision=8), "runtime.precision = 8: Value error, must be one of 32, bf16-mixed, 16-mixed"),
        (lambda r: r["runtime"].update(threads=-1), "runtime.threads = -1: Value error, must be 'auto'"),
        (lambda r: r["runtime"].update(threads="many"), "runtime.threads = 'many': Value error, must be 'auto' (a share of the cores"),
        (lambda r: r["profiles"]["paper"]["runtime"].update(threads=1.5), "profiles.paper.runtime.threads = 1.5: Value error, must be 'auto'"),
        (lambda r: r["runtime"].update(gpus=2), "runtime.gpus = 2: unknown key; allowed keys: checkpoint_every_s, device, precision, threads"),
        (lambda r: r["profiles"]["paper"]["runtime"].update(device="tpu"), "profiles.paper.runtime.device = 'tpu'"),
    ],
)
def test_bad_runtime_values_name_the_key(raw, mutate, expected):
    mutate(raw)
    with pytest.raises(ParamsError) as err:
        validate_params(raw)
    assert str(err.value).startswith(expected)


def test_cuda_asked_for_without_one_stops_naming_the_key(raw, monkeypatch, tmp_path):
    import torch

    from semstruct.config import runtime_params
    from semstruct.run import run_chapter

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    raw["runtime"]["device"] = "cuda"
    with pytest.raises(ParamsError, match=r"^runtime\.device = 'cuda': 'cuda' asked for, but torch sees no CUDA device"):
        runtime_params(raw, "default")
    raw["runtime"]["device"] = "cpu"
    raw["profiles"]["paper"]["runtime"]["precision"] = "16-mixed"
    with pytest.raises(ParamsError, match=r"^profiles\.paper\.runtime\.precision = '16-mixed': 16-mixed needs a CUDA device"):
        runtime_params(raw, "paper")
    # through the runner: it stops before the notebook runs and writes nothing
    raw["profiles"]["paper"]["runtime"]["precision"] = "bf16-mixed"
    raw["runtime"]["device"] = "cuda:1"
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(ParamsError, match=r"^runtime\.device = 'cuda:1'"):
        run_chapter("ch7_wireframes", root=tmp_path)
    assert not (tmp_path / "reports").exists()
