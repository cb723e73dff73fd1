"""The patient without the table (core/body_mask.py): a CT phantom lying on a table and a
head rest keeps every voxel of its body and loses the table's; a study without one, or not
a CT, is left as it is."""
import numpy as np

from volumina.core.body_mask import body_mask, components, without_table
from volumina.core.volume import Volume


def _ct_on_a_table(shape=(60, 120, 100), spacing=(2.0, 1.0, 1.0)):
    z, y, x = np.indices(shape).astype(float)
    zz, yy, xx = z * spacing[0], y * spacing[1], x * spacing[2]
    data = np.full(shape, -1000, np.int16)
    body = ((zz - 60) / 50) ** 2 + ((yy - 55) / 40) ** 2 + ((xx - 50) / 35) ** 2 <= 1
    data[body] = 40
    skull = body & ~(((zz - 60) / 45) ** 2 + ((yy - 55) / 35) ** 2 + ((xx - 50) / 30) ** 2 <= 1)
    data[skull] = 900
    table = (yy >= 104) & (yy <= 110)                     # 9 mm of air below the body's lowest point (95)
    data[table] = 250
    rest = ((zz - 60) / 50) ** 2 + ((xx - 50) / 45) ** 2 <= 1
    rest &= (yy >= 99) & (yy <= 101)                      # a head rest, 4 mm below the body
    data[rest] = 300
    return data, body, table | rest, spacing


def test_the_table_and_head_rest_go_and_every_body_voxel_stays():
    data, body, table, spacing = _ct_on_a_table()
    v = without_table(Volume(data.copy(), spacing, modality="CT", unit="HU"))
    assert np.array_equal(v.data[body], data[body])                     # the body exactly as it was
    assert (v.data[table] == -1000).all()                               # the table and the rest are air
    assert v.meta["table_removed"]["parts"] >= 1              # (the rest and the table touch: one part or two)
    assert any("table and head rest are left out" in n for n in v.meta["notes"])
    assert "--keep-table" in v.meta["notes"][-1]


def test_a_study_without_a_table_or_not_a_ct_is_left_alone():
    data, body, _, spacing = _ct_on_a_table()
    alone = np.where(body, data, -1000).astype(np.int16)
    mask, facts = body_mask(alone, spacing)
    assert mask is None and facts["parts"] == 0
    v = Volume(alone.copy(), spacing, modality="CT")
    assert without_table(v).data is v.data
    mr = Volume(data.copy(), spacing, modality="MR")
    assert np.array_equal(without_table(mr).data, data)


def test_components_label_each_part_by_its_smallest_index():
    m = np.zeros((4, 5, 6), bool)
    m[0, 0, :3] = True             # part A: indices 0..2
    m[3, 4, 5] = True              # part B: a single voxel, the last index
    m[1:3, 2, 2] = True            # part C: two voxels stacked
    lab = components(m)
    assert set(np.unique(lab)) == {-1, 0, m.size - 1, int(np.ravel_multi_index((1, 2, 2), m.shape))}
    assert (lab[0, 0, :3] == 0).all() and lab[3, 4, 5] == m.size - 1
    # a long winding part converges too (a serpentine through a 40 x 40 plane)
    s = np.zeros((1, 40, 40), bool)
    s[0, ::2, :] = True
    s[0, 1::4, -1] = True
    s[0, 3::4, 0] = True
    assert len(np.unique(components(s)[s])) == 1
