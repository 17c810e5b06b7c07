"""Nothing outside the store folder is read: a version with a symbolic link in it, or a version or dataset
folder that is one, is not listed, verified, shown, viewed or trained on, and each says so in one line."""

import shutil

import pytest

from pomdp_cli import main as pomdp_main
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import IntegrityError
from tests.fixtures.commands import TINY_TRAIN, collected

DATA = "data/chunk-000/file-000.parquet"


def link_file(store, outside, rel):
    """Move one file of demo@r1 out of the store and leave a link to it (the same bytes) in its place."""
    path = store.root / "demo" / "r1" / rel
    target = outside / rel.replace("/", "_")
    shutil.copyfile(path, target)
    path.unlink()
    path.symlink_to(target)


def link_folder(store, outside, rel):
    """Move a folder of the store out of it and leave a link to it in its place."""
    path = store.root / rel
    target = outside / rel.replace("/", "_")
    shutil.copytree(path, target, symlinks=True)
    shutil.rmtree(path)
    path.symlink_to(target, target_is_directory=True)


LINKS = {
    "data-file": (link_file, DATA),
    "meta-file": (link_file, "meta/info.json"),
    "manifest": (link_file, "manifest.json"),
    "version-folder": (link_folder, "demo/r1"),
    "dataset-folder": (link_folder, "demo"),
}


@pytest.mark.parametrize("case", list(LINKS), ids=list(LINKS))
def test_a_version_reaching_outside_the_store_is_refused_everywhere(capsys, store, tmp_path, case):
    ref = collected(capsys, "demo")
    outside = tmp_path / "outside"
    outside.mkdir()
    make_link, rel = LINKS[case]
    make_link(store, outside, rel)

    assert pomdp_main(["datasets", "list"]) == 1  # its only dataset cannot be read
    out, err = capsys.readouterr()
    assert "demo" not in out and f"warning: {ref}:" in err and "symbolic link" in err
    gif = tmp_path / "episode.gif"
    for argv in (
        ["datasets", "verify", ref, "--quiet"],
        ["datasets", "show", ref],
        ["datasets", "view", ref, "--gif", str(gif)],
        ["train", "--policy", "lstm", "--dataset", ref, "--out", str(tmp_path / "run"), *TINY_TRAIN],
    ):
        assert pomdp_main(argv) == 1, argv
        out, err = capsys.readouterr()
        assert err.count("\n") == 1 and "symbolic link" in err and "nothing outside the store" in err, argv
        assert "Traceback" not in err
    assert not gif.exists() and not (tmp_path / "run" / "final").exists()


def test_the_loader_refuses_a_linked_file_in_any_folder_with_a_manifest(capsys, store, tmp_path):
    ref = collected(capsys, "demo")
    outside = tmp_path / "outside"
    outside.mkdir()
    link_file(store, outside, DATA)
    with pytest.raises(IntegrityError, match=f"{DATA} is a symbolic link"):
        EpisodeTensors.from_folder(store.root / "demo" / "r1")
    assert ref == "demo@r1"
