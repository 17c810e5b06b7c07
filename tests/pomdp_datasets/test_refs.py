import pytest

from pomdp_datasets.errors import BadInputError
from pomdp_datasets.refs import DatasetRef, format_version, parse_ref, version_number


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("memory-s11-dp-left_room@r3", DatasetRef("memory-s11-dp-left_room", "r3")),
        ("doorkey", DatasetRef("doorkey")),
        ("hub:org/repo@r12", DatasetRef("org/repo", "r12", hub=True)),
        ("hub:Org/Repo", DatasetRef("Org/Repo", None, hub=True)),
    ],
    ids=["name-version", "name-latest", "hub-version", "hub-latest"],
)
def test_parse_ref_accepts_the_documented_forms(text, expected):
    assert parse_ref(text) == expected
    assert str(parse_ref(text)) == text


@pytest.mark.parametrize(
    "text",
    ["name@", "@r1", "hub:x", "hub:x@r1", "name@v3", "name@3", "name@1.0", "name@r0", "Bad Name", "", "hub:"],
    ids=lambda t: t or "empty",
)
def test_parse_ref_rejects_malformed_refs_naming_them(text):
    with pytest.raises(BadInputError) as err:
        parse_ref(text)
    assert repr(text) in str(err.value) or repr(text.partition("@")[2]) in str(err.value)


def test_versions_never_parse_as_pep440():
    from packaging.version import InvalidVersion, Version

    for number in (1, 2, 10, 99):
        with pytest.raises(InvalidVersion):
            Version(format_version(number))
        assert version_number(format_version(number)) == number
