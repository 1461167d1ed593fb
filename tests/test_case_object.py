"""The case keys' declarations: one per key (default, kind, check, unit, help)."""
from hybrid import case as casefile


def test_every_key_declares_its_help_a_number_its_si_unit_and_a_name_none():
    """A name (a choice among registered laws, a switch) has no unit; "-" is a dimensionless
    number's, "d" a length in grain diameters."""
    for section, fields in casefile.SCHEMA.items():
        for key, fld in fields.items():
            assert fld.help.strip(), f"[{section}] {key} declares no help"
            if fld.kind in (int, float):
                assert fld.unit, f"[{section}] {key} declares no unit"
            else:
                assert fld.unit == "", f"[{section}] {key} is a name and has no unit"
