#!/usr/bin/python3
# terrascene sample-data generator.  GPL-2.0-or-later.
#
#   /usr/bin/python3 samples/generate.py samples/hilla
#
# Writes, deterministically (fixed seeds, Python standard library only, no
# clock, no platform-dependent formatting), into the given folder:
#
#   parcels.gpkg    layer `parcels`, MultiPolygon, EPSG:32638, ~60 farm
#                   parcels near Hilla (Iraq) with corn/wheat/barley/unused
#                   areas in square metres
#   elevation.gpkg  layer `elevation`, PointZ (+ a `z` field), EPSG:32638:
#                   floodplain, a canal with a levee, a steep tell and a
#                   gentle mound
#   textures/{corn,wheat,barley,soil}.png   512x512 seamless procedural
#   textures.csv    id,vegetation,path  (corn, wheat, barley, unused)
#
# The GeoPackages are written with the sqlite3 module following OGC
# GeoPackage 1.2.1 (application_id 'GPKG', user_version 10200, the three
# required gpkg_spatial_ref_sys rows plus EPSG:32638, gpkg_contents,
# gpkg_geometry_columns, GeoPackageBinary headers + ISO WKB).  No R-tree
# index is written: its triggers call ST_* SQL functions that only
# GeoPackage-aware clients (GDAL, QGIS) provide, and tests that edit the
# files with plain sqlite3 would fail on them.  The PNGs are written with
# zlib + struct.  See samples/README.md.

import math
import os
import random
import sqlite3
import struct
import sys
import zlib

# ---------------------------------------------------------------------------
# Site: local coordinates (metres) are offsets from this UTM 38N origin.
# Hilla city centre (44.43 E, 32.48 N) is at about E 446442, N 3593785.
E0 = 445800.0
N0 = 3593200.0
SIZE = 1200.0            # the parcels tile [0, SIZE] x [0, SIZE] (local)
MARGIN = 100.0           # elevation points extend this far beyond
SEED = 20260113

SRS_ID = 32638
WKT_32638 = (
    'PROJCS["WGS 84 / UTM zone 38N",GEOGCS["WGS 84",DATUM["WGS_1984",'
    'SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],'
    'AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],'
    'UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],'
    'AUTHORITY["EPSG","4326"]],PROJECTION["Transverse_Mercator"],'
    'PARAMETER["latitude_of_origin",0],PARAMETER["central_meridian",45],'
    'PARAMETER["scale_factor",0.9996],PARAMETER["false_easting",500000],'
    'PARAMETER["false_northing",0],UNIT["metre",1,AUTHORITY["EPSG","9001"]],'
    'AXIS["Easting",EAST],AXIS["Northing",NORTH],AUTHORITY["EPSG","32638"]]')
WKT_4326 = (
    'GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,'
    'AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0,'
    'AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,'
    'AUTHORITY["EPSG","9122"]],AXIS["Latitude",NORTH],AXIS["Longitude",EAST],'
    'AUTHORITY["EPSG","4326"]]')
LAST_CHANGE = '2026-01-13T00:00:00.000Z'   # fixed: the files must not depend on the clock

VEG = ('corn', 'wheat', 'barley', 'unused')


# ---------------------------------------------------------------------------
# Terrain
def canal_x(y):
    """Local x of the canal centreline at local y (it meanders north-south)."""
    return (610.0 + 38.0 * math.sin(2.0 * math.pi * y / 1500.0 + 0.6)
            + 9.0 * math.sin(2.0 * math.pi * y / 330.0 + 1.3))


CANAL_HALF = 20.0        # half-width of the canal corridor (outer levee toe)
TELL = (905.0, 690.0)    # steep archaeological mound (tell), local x, y
MOUND = (255.0, 385.0)   # low, gentle mound


def plain_z(x, y):
    """Floodplain: ~31.5-34.5 m, falling gently to the south-east."""
    return (34.0 - 0.0012 * y - 0.0009 * x
            + 0.25 * math.sin(x / 97.0) * math.cos(y / 131.0)
            + 0.12 * math.sin((x + 2.0 * y) / 41.0))


def levee_dz(d):
    """Canal cross-section relative to the plain at offset d from the centre:
    channel bed, steep inner banks, levee crest, outer slopes (~27 deg)."""
    t = abs(d)
    if t <= 4.0:
        return -2.5
    if t <= 9.0:
        return -2.5 + 6.0 * (t - 4.0) / 5.0        # inner bank, ~50 deg
    if t <= 13.0:
        return 3.5                                  # crest, a track on top
    if t <= CANAL_HALF:
        return 3.5 * (CANAL_HALF - t) / (CANAL_HALF - 13.0)
    return 0.0


def tell_dz(x, y):
    """A tell: flat-topped mound 22 m high, ~300 m across with its apron, and
    flanks of about 37 degrees, large enough to cover parts of a dozen
    parcels (so that top-down draping visibly stretches there)."""
    dx = (x - TELL[0]) / 1.12
    dy = y - TELL[1]
    r = math.hypot(dx, dy)
    th = math.atan2(dy, dx)
    r = r * (1.0 + 0.06 * math.sin(3.0 * th + 0.4) + 0.03 * math.sin(7.0 * th))
    if r <= 40.0:
        return 22.0 - 0.0015 * r * r                # gently domed top
    if r <= 64.0:
        top = 22.0 - 0.0015 * 40.0 * 40.0           # 19.6
        return top + (4.0 - top) * (r - 40.0) / 24.0   # flank ~33-37 deg
    if r <= 140.0:
        u = (r - 64.0) / 76.0
        return 4.0 * (1.0 - u) * (1.0 - u)          # debris apron
    return 0.0


def mound_dz(x, y):
    r2 = (x - MOUND[0]) ** 2 + ((y - MOUND[1]) / 0.8) ** 2
    return 7.0 * math.exp(-r2 / (38.0 * 38.0))


def terrain_z(x, y):
    z = plain_z(x, y)
    d = x - canal_x(y)
    if abs(d) < CANAL_HALF:
        z += levee_dz(d)
    return z + tell_dz(x, y) + mound_dz(x, y)


# ---------------------------------------------------------------------------
# Parcels: two quadrilateral grids (west and east of the canal) whose cells
# are merged into parcels.  Every grid edge is one polyline shared by the two
# cells beside it, so neighbouring parcels share their boundary vertices.
def r2(v):
    return round(v, 2)


class Grid:
    def __init__(self, rng, side, col_x, row_y):
        self.side = side
        self.nc = len(col_x) - 1
        self.nr = len(row_y) - 1
        self.node = {}
        slant = [0.0] + [rng.choice((0.0, 0.0, rng.uniform(-0.035, 0.035)))
                         for _ in range(self.nr - 1)] + [0.0]
        for j, yj in enumerate(row_y):
            for i, xi in enumerate(col_x):
                bank = (side == 'W' and i == self.nc) or (side == 'E' and i == 0)
                edge_y = j in (0, self.nr)
                jx = 0.0 if bank or rng.random() < 0.35 else rng.uniform(-10.0, 10.0)
                if i in (0, self.nc) and not bank:
                    jx *= 0.4
                y = yj if edge_y else yj + slant[j] * (xi - 600.0) + (
                    0.0 if rng.random() < 0.5 else rng.uniform(-5.0, 5.0))
                if edge_y:
                    y = yj + rng.uniform(-3.0, 3.0) if 0 < i < self.nc else yj
                if bank:
                    x = canal_x(y) + (-CANAL_HALF if side == 'W' else CANAL_HALF)
                else:
                    x = xi + jx
                self.node[i, j] = (r2(x), r2(y))
        # Edge polylines (interior points only).  Vertical edges on the
        # canal bank follow it; a few others get a kink (a ditch bend).
        self.vpts = {}
        for j in range(self.nr):
            for i in range(self.nc + 1):
                a, b = self.node[i, j], self.node[i, j + 1]
                bank = (side == 'W' and i == self.nc) or (side == 'E' and i == 0)
                pts = []
                if bank:
                    n = max(2, int((b[1] - a[1]) / 22.0))
                    off = -CANAL_HALF if side == 'W' else CANAL_HALF
                    for k in range(1, n):
                        y = a[1] + (b[1] - a[1]) * k / n
                        pts.append((r2(canal_x(y) + off), r2(y)))
                elif rng.random() < 0.2:
                    t = rng.uniform(0.3, 0.7)
                    pts.append((r2(a[0] + (b[0] - a[0]) * t + rng.uniform(-6.0, 6.0)),
                                r2(a[1] + (b[1] - a[1]) * t)))
                self.vpts[i, j] = pts
        self.hpts = {}
        for j in range(self.nr + 1):
            for i in range(self.nc):
                pts = []
                if 0 < j < self.nr and rng.random() < 0.12:
                    a, b = self.node[i, j], self.node[i + 1, j]
                    t = rng.uniform(0.3, 0.7)
                    pts.append((r2(a[0] + (b[0] - a[0]) * t),
                                r2(a[1] + (b[1] - a[1]) * t + rng.uniform(-5.0, 5.0))))
                self.hpts[i, j] = pts

    def cell_edges(self, i, j):
        """Directed edges of cell (i, j), counter-clockwise: (key, fwd)."""
        s = self.side
        return [((s, 'H', i, j), True), ((s, 'V', i + 1, j), True),
                ((s, 'H', i, j + 1), False), ((s, 'V', i, j), False)]

    def edge_points(self, key, fwd):
        _, kind, i, j = key
        if kind == 'H':
            pts = [self.node[i, j]] + self.hpts[i, j] + [self.node[i + 1, j]]
        else:
            pts = [self.node[i, j]] + self.vpts[i, j] + [self.node[i, j + 1]]
        return pts if fwd else pts[::-1]

    def cell_ring(self, i, j):
        return union_rings({self: [(i, j)]})[0]


def ring_area(ring):
    """Signed shoelace area of a closed ring (first == last)."""
    a = 0.0
    x0, y0 = ring[0]
    for k in range(len(ring) - 1):
        xa, ya = ring[k][0] - x0, ring[k][1] - y0
        xb, yb = ring[k + 1][0] - x0, ring[k + 1][1] - y0
        a += xa * yb - xb * ya
    return 0.5 * a


def union_rings(cells_by_grid):
    """Boundary rings of a union of grid cells (edges used once, chained)."""
    used = {}
    order = []
    for g, cells in cells_by_grid.items():
        for (i, j) in cells:
            for key, fwd in g.cell_edges(i, j):
                if key in used:
                    del used[key]        # shared inside the parcel
                    order.remove(key)
                else:
                    used[key] = (g, fwd)
                    order.append(key)
    # chain: start point -> polyline
    nxt = {}
    for key in order:
        g, fwd = used[key]
        pts = g.edge_points(key, fwd)
        nxt[pts[0]] = pts
    rings = []
    while nxt:
        start = min(nxt)                 # deterministic start vertex
        ring = [start]
        p = start
        while True:
            pts = nxt.pop(p)
            ring.extend(pts[1:])
            p = pts[-1]
            if p == start:
                break
        rings.append(ring)
    return rings


def rect_ring(cx, cy, w, h, ang):
    c, s = math.cos(ang), math.sin(ang)
    pts = []
    for (u, v) in ((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)):
        pts.append((r2(cx + u * c - v * s), r2(cy + u * s + v * c)))
    return pts + [pts[0]]


def split_widths(rng, total, n, lo, hi):
    w = [rng.uniform(lo, hi) for _ in range(n)]
    k = total / sum(w)
    return [v * k for v in w]


def make_parcels():
    rng = random.Random(SEED)
    # West side: 4 columns from x=0 to the canal bank, 13 rows.
    wx = [0.0]
    for w in split_widths(rng, 460.0, 3, 110.0, 190.0):
        wx.append(wx[-1] + w)
    wx.append(600.0)                     # placeholder: bank nodes follow the canal
    wy = [0.0]
    for h in split_widths(rng, SIZE, 13, 70.0, 125.0):
        wy.append(wy[-1] + h)
    wy[-1] = SIZE
    # East side: bank, then 4 columns to x=SIZE, 12 rows.
    ex = [600.0, 745.0]
    for w in split_widths(rng, SIZE - 745.0, 3, 120.0, 200.0):
        ex.append(ex[-1] + w)
    ex[-1] = SIZE
    ey = [0.0]
    for h in split_widths(rng, SIZE, 12, 75.0, 130.0):
        ey.append(ey[-1] + h)
    ey[-1] = SIZE
    gw = Grid(rng, 'W', wx, wy)
    ge = Grid(rng, 'E', ex, ey)

    def cell_area(g, c):
        return abs(ring_area(g.cell_ring(*c)))

    taken = {}
    parcels = []          # list of dict(cells={grid: [...]}, holes=[...], kind=...)

    def claim(cells_by_grid, kind):
        for g, cells in cells_by_grid.items():
            for c in cells:
                taken[g.side, c] = True
        parcels.append({'cells': cells_by_grid, 'holes': [], 'kind': kind})
        return parcels[-1]

    # Reserved first: the canal-split MultiPolygon (one bank cell each side),
    # the gaps (land no parcel covers), the parcels with holes.
    split = claim({gw: [(gw.nc - 1, 4)], ge: [(0, 4)]}, 'split')
    for c in ((1, 7), (3, 1)):
        taken['W', c] = True             # gaps west
    taken['E', (2, 7)] = True            # gap east
    big = [(2, 8), (3, 8), (2, 9), (3, 9), (2, 10), (3, 10)]   # a large estate field
    while sum(cell_area(ge, c) for c in big) > 82000.0:
        big.pop()
    claim({ge: big}, 'estate')
    yard = claim({gw: [(1, 2)]}, 'yard')
    orchard = claim({ge: [(2, 2)]}, 'orchard')

    shapes = [((0, 0),), ((0, 0),), ((0, 0),), ((0, 0),), ((0, 0), (1, 0)),
              ((0, 0), (0, 1)), ((0, 0), (1, 0), (0, 1)), ((0, 0), (1, 0), (1, 1)),
              ((0, 0), (0, 1), (1, 1)), ((0, 0), (1, 0), (0, 1), (1, 1))]
    for g in (gw, ge):
        for j in range(g.nr):
            for i in range(g.nc):
                if (g.side, (i, j)) in taken:
                    continue
                for _ in range(6):
                    shp = rng.choice(shapes)
                    cells = [(i + a, j + b) for a, b in shp]
                    if all(0 <= c[0] < g.nc and 0 <= c[1] < g.nr
                           and (g.side, c) not in taken for c in cells):
                        area = sum(cell_area(g, c) for c in cells)
                        if area <= 80000.0 or len(cells) == 1:
                            break
                else:
                    cells = [(i, j)]
                claim({g: cells}, 'L' if len(cells) == 3 else 'field')

    # Holes: a farmhouse yard (land no parcel covers) and an orchard's hole
    # filled exactly by a small walled garden parcel (0.3 ha).
    r = gw.cell_ring(1, 2)
    cx = sum(p[0] for p in r[:-1]) / (len(r) - 1)
    cy = sum(p[1] for p in r[:-1]) / (len(r) - 1)
    yard['holes'].append(rect_ring(cx - 8.0, cy + 5.0, 38.0, 27.0, 0.21)[::-1])
    r = ge.cell_ring(2, 2)
    cx = sum(p[0] for p in r[:-1]) / (len(r) - 1)
    cy = sum(p[1] for p in r[:-1]) / (len(r) - 1)
    garden = rect_ring(cx + 6.0, cy - 4.0, 55.5, 55.0, -0.12)   # CCW
    orchard['holes'].append(garden[::-1])                        # CW hole
    parcels.append({'cells': None, 'rings': [[garden]], 'holes': [], 'kind': 'garden'})

    # Geometry of each parcel: list of polygons, each [outer, hole, ...].
    for p in parcels:
        if p['cells'] is not None:
            rings = union_rings(p['cells'])
            outers = [rg for rg in rings if ring_area(rg) > 0]
            inners = [rg for rg in rings if ring_area(rg) < 0]
            assert not inners and len(outers) == sum(1 for _ in p['cells'])
            polys = [[o] for o in outers]
            for h in p['holes']:
                polys[0].append(h)
            p['rings'] = polys
        p['area'] = sum(ring_area(rg) for poly in p['rings'] for rg in poly)
    return rng, parcels


def assign_areas(rng, parcels):
    """Vegetation areas (m^2) summing to the parcel area up to rounding."""
    n = len(parcels)
    special = {}
    idx = list(range(n))
    rng.shuffle(idx)
    for k, kind in zip(idx, ('zero', 'zero', 'zero', 'tie_cw', 'tie_wb',
                             'tie_bu', 'tie_cb', 'null_some', 'null_zero')):
        special[k] = kind
    for k, p in enumerate(parcels):
        A = p['area']
        kind = special.get(k)
        if p['kind'] == 'garden':
            kind = 'garden'
        v = {'corn': 0.0, 'wheat': 0.0, 'barley': 0.0, 'unused': 0.0}
        if kind == 'zero':
            pass
        elif kind == 'null_zero':          # unsurveyed: zeros and NULLs only
            v = {'corn': 0.0, 'wheat': None, 'barley': None, 'unused': 0.0}
        elif kind and kind.startswith('tie'):
            a, b = {'tie_cw': ('corn', 'wheat'), 'tie_wb': ('wheat', 'barley'),
                    'tie_bu': ('barley', 'unused'), 'tie_cb': ('corn', 'barley')}[kind]
            half = r2(A * rng.uniform(0.38, 0.45))
            v[a] = v[b] = half
            rest = [t for t in VEG if t not in (a, b)][0]
            v[rest] = r2(A - 2.0 * half)
        elif kind == 'garden':
            v['corn'] = r2(A * 0.3)
            v['unused'] = r2(A - v['corn'])
        else:
            dom = rng.choices(VEG, weights=(0.32, 0.3, 0.26, 0.12))[0]
            others = [t for t in VEG if t != dom]
            rng.shuffle(others)
            m = rng.choice((0, 0, 1, 1, 2))
            if m == 0:
                v[dom] = A
            else:
                fdom = rng.uniform(0.55, 0.9)
                v[dom] = A * fdom
                rest = A - v[dom]
                if m == 1:
                    v[others[0]] = rest
                else:
                    s = rng.uniform(0.3, 0.7)
                    v[others[0]] = rest * s
                    v[others[1]] = rest * (1.0 - s)
            # round, the dominant one takes the rounding remainder
            for t in VEG:
                if t != dom:
                    v[t] = r2(v[t])
            v[dom] = r2(A - sum(v[t] for t in VEG if t != dom))
            if kind == 'null_some':
                # barley unknown (NULL); the others still sum to the area
                moved = v['barley']
                v['barley'] = None
                v[dom if dom != 'barley' else 'unused'] = r2(
                    v[dom if dom != 'barley' else 'unused'] + moved)
        p['veg'] = v
        p['special'] = kind


OWNERS = ('Al-Janabi', 'Al-Hilli', 'Al-Khafaji', 'Al-Tai', 'Al-Musawi',
          'Al-Shammari', 'Al-Obaidi', 'Al-Jubouri', 'Al-Karawi', 'Al-Zubaidi')


# ---------------------------------------------------------------------------
# GeoPackage writing (OGC 12-128r15, GeoPackage 1.2.1)
def gpkg_header(srs_id, env):
    """GeoPackageBinary header, little endian; env = (minx, maxx, miny, maxy)
    or None (no envelope)."""
    flags = 0x01 | ((1 << 1) if env else 0)     # byte order LE, envelope xy
    h = b'GP' + struct.pack('<BBi', 0, flags, srs_id)
    if env:
        h += struct.pack('<4d', *env)
    return h


def wkb_multipolygon(polys):
    out = [struct.pack('<BII', 1, 6, len(polys))]
    for poly in polys:
        out.append(struct.pack('<BII', 1, 3, len(poly)))
        for ring in poly:
            out.append(struct.pack('<I', len(ring)))
            for (x, y) in ring:
                out.append(struct.pack('<2d', E0 + x, N0 + y))
    return b''.join(out)


def wkb_pointz(x, y, z):
    return struct.pack('<BI3d', 1, 1001, E0 + x, N0 + y, z)


def gpkg_open(path):
    for p in (path, path + '-journal', path + '-wal', path + '-shm'):
        if os.path.exists(p):
            os.remove(p)
    db = sqlite3.connect(path, isolation_level=None)
    db.execute('PRAGMA page_size = 4096')
    db.execute('PRAGMA journal_mode = DELETE')
    db.execute('PRAGMA application_id = %d' % 0x47504B47)
    db.execute('PRAGMA user_version = 10200')
    db.execute('BEGIN')
    db.execute('''CREATE TABLE gpkg_spatial_ref_sys (
        srs_name TEXT NOT NULL, srs_id INTEGER NOT NULL PRIMARY KEY,
        organization TEXT NOT NULL, organization_coordsys_id INTEGER NOT NULL,
        definition TEXT NOT NULL, description TEXT)''')
    rows = [('Undefined cartesian SRS', -1, 'NONE', -1, 'undefined',
             'undefined cartesian coordinate reference system'),
            ('Undefined geographic SRS', 0, 'NONE', 0, 'undefined',
             'undefined geographic coordinate reference system'),
            ('WGS 84 geodetic', 4326, 'EPSG', 4326, WKT_4326,
             'longitude/latitude coordinates in decimal degrees on the WGS 84 spheroid'),
            ('WGS 84 / UTM zone 38N', SRS_ID, 'EPSG', SRS_ID, WKT_32638, None)]
    db.executemany('INSERT INTO gpkg_spatial_ref_sys VALUES (?,?,?,?,?,?)', rows)
    db.execute('''CREATE TABLE gpkg_contents (
        table_name TEXT NOT NULL PRIMARY KEY, data_type TEXT NOT NULL,
        identifier TEXT UNIQUE, description TEXT DEFAULT '',
        last_change DATETIME NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now')),
        min_x DOUBLE, min_y DOUBLE, max_x DOUBLE, max_y DOUBLE, srs_id INTEGER,
        CONSTRAINT fk_gc_r_srs_id FOREIGN KEY (srs_id)
          REFERENCES gpkg_spatial_ref_sys(srs_id))''')
    db.execute('''CREATE TABLE gpkg_geometry_columns (
        table_name TEXT NOT NULL, column_name TEXT NOT NULL,
        geometry_type_name TEXT NOT NULL, srs_id INTEGER NOT NULL,
        z TINYINT NOT NULL, m TINYINT NOT NULL,
        CONSTRAINT pk_geom_cols PRIMARY KEY (table_name, column_name),
        CONSTRAINT uk_gc_table_name UNIQUE (table_name),
        CONSTRAINT fk_gc_tn FOREIGN KEY (table_name) REFERENCES gpkg_contents(table_name),
        CONSTRAINT fk_gc_srs FOREIGN KEY (srs_id) REFERENCES gpkg_spatial_ref_sys (srs_id))''')
    return db


def gpkg_layer(db, table, geom_type, z, columns, desc, extent):
    cols = ',\n  '.join('"%s" %s' % c for c in columns)
    db.execute('CREATE TABLE "%s" (\n  "fid" INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,\n'
               '  "geom" %s,\n  %s)' % (table, geom_type, cols))
    db.execute('INSERT INTO gpkg_contents VALUES (?,?,?,?,?,?,?,?,?,?)',
               (table, 'features', table, desc, LAST_CHANGE,
                extent[0], extent[1], extent[2], extent[3], SRS_ID))
    db.execute('INSERT INTO gpkg_geometry_columns VALUES (?,?,?,?,?,?)',
               (table, 'geom', geom_type, SRS_ID, z, 0))


def gpkg_close(db):
    db.execute('COMMIT')
    db.execute('VACUUM')
    db.close()


def write_parcels(path, parcels):
    xs = [E0 + x for p in parcels for poly in p['rings'] for rg in poly for (x, _) in rg]
    ys = [N0 + y for p in parcels for poly in p['rings'] for rg in poly for (_, y) in rg]
    db = gpkg_open(path)
    gpkg_layer(db, 'parcels', 'MULTIPOLYGON', 0,
               [('name', 'TEXT')] + [(t, 'REAL') for t in VEG],
               'Farm parcels near Hilla, Iraq (synthetic, terrascene sample); '
               'vegetation areas in square metres',
               (min(xs), min(ys), max(xs), max(ys)))
    for p in parcels:
        ex = [E0 + x for poly in p['rings'] for (x, _) in poly[0]]
        ey = [N0 + y for poly in p['rings'] for (_, y) in poly[0]]
        blob = gpkg_header(SRS_ID, (min(ex), max(ex), min(ey), max(ey))) + \
            wkb_multipolygon(p['rings'])
        v = p['veg']
        db.execute('INSERT INTO parcels VALUES (?,?,?,?,?,?,?)',
                   (p['fid'], blob, p['name'], v['corn'], v['wheat'], v['barley'],
                    v['unused']))
    gpkg_close(db)


def write_elevation(path, pts):
    db = gpkg_open(path)
    gpkg_layer(db, 'elevation', 'POINT', 1, [('z', 'REAL')],
               'Ground elevation points (m), synthetic: floodplain, canal levee, tell',
               (E0 + min(p[0] for p in pts), N0 + min(p[1] for p in pts),
                E0 + max(p[0] for p in pts), N0 + max(p[1] for p in pts)))
    db.executemany('INSERT INTO elevation VALUES (?,?,?)',
                   [(k + 1, gpkg_header(SRS_ID, None) + wkb_pointz(x, y, z), z)
                    for k, (x, y, z) in enumerate(pts)])
    gpkg_close(db)


# ---------------------------------------------------------------------------
# Elevation points
def make_points():
    rng = random.Random(SEED + 1)
    pts = []
    lo, hi = -MARGIN, SIZE + MARGIN

    def add(x, y):
        x, y = r2(x), r2(y)
        pts.append((x, y, round(terrain_z(x, y), 3)))

    # 1. floodplain: jittered grid, 36 m, away from the canal and the tell
    step = 36.0
    n = int(round((hi - lo) / step))
    for j in range(n + 1):
        for i in range(n + 1):
            x, y = lo + i * step, lo + j * step
            edge = i in (0, n) or j in (0, n)
            if not edge:
                x += rng.uniform(-10.0, 10.0)
                y += rng.uniform(-10.0, 10.0)
            if not edge and abs(x - canal_x(y)) < CANAL_HALF + 4.0:
                continue
            if not edge and math.hypot(x - TELL[0], y - TELL[1]) < 175.0:
                continue
            add(x, y)
    # 2. canal: cross-sections every 14 m through the levee's break lines
    offs = (-CANAL_HALF, -16.5, -13.0, -9.0, -4.0, 0.0, 4.0, 9.0, 13.0, 16.5, CANAL_HALF)
    y = lo + 5.0
    while y < hi - 5.0:
        for d in offs:
            yy = y + rng.uniform(-2.0, 2.0)
            add(canal_x(yy) + d, yy)
        y += 14.0
    # 3. tell: rings, radially aligned on the flanks so the slope is captured
    rings = [0, 10, 20, 30, 40, 43, 46, 49, 52, 55, 58, 61, 64, 68, 76, 88, 102, 118, 140, 162]
    flank_n = 72
    for rr in rings:
        if rr == 0:
            add(TELL[0], TELL[1])
            continue
        if 40 <= rr <= 68:
            nn, ph = flank_n, 0.0
        else:
            nn, ph = max(6, int(round(2.0 * math.pi * rr / 7.0))), rng.uniform(0, 1)
        for k in range(nn):
            th = 2.0 * math.pi * (k + ph) / nn
            # points sit on the distorted ring so flank points stay on the flank
            dist = 1.0 + 0.06 * math.sin(3.0 * th + 0.4) + 0.03 * math.sin(7.0 * th)
            add(TELL[0] + 1.12 * rr / dist * math.cos(th), TELL[1] + rr / dist * math.sin(th))
    # 4. gentle mound: a denser jittered patch
    for k in range(140):
        a = rng.uniform(0, 2 * math.pi)
        rr = 95.0 * math.sqrt(rng.random())
        add(MOUND[0] + rr * math.cos(a), MOUND[1] + 0.8 * rr * math.sin(a))
    # drop near-duplicates (closer than 1 m), keep order deterministic
    cell = {}
    out = []
    for p in pts:
        key = (int(math.floor(p[0])), int(math.floor(p[1])))
        ok = True
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for q in cell.get((key[0] + dx, key[1] + dy), ()):
                    if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 < 1.0:
                        ok = False
        if ok:
            cell.setdefault(key, []).append(p)
            out.append(p)
    return out


# ---------------------------------------------------------------------------
# Textures: 512x512 RGB, seamless (everything wraps modulo 512).
TS = 512
MASK = TS - 1
LIGHT = (-0.6, -0.8)       # direction towards the sun in image coords (x right, y down)


class Canvas:
    def __init__(self, col):
        n = TS * TS
        self.r = [float(col[0])] * n
        self.g = [float(col[1])] * n
        self.b = [float(col[2])] * n

    def blend(self, k, col, a):
        r, g, b = self.r, self.g, self.b
        r[k] += (col[0] - r[k]) * a
        g[k] += (col[1] - g[k]) * a
        b[k] += (col[2] - b[k]) * a

    def capsule(self, x0, y0, x1, y1, r0, r1, c0, c1, alpha=1.0, lat=0.0):
        """Tapered stroke from (x0,y0) radius r0 colour c0 to (x1,y1) r1 c1.
        lat shades across the stroke: the side facing the light is brighter."""
        dx, dy = x1 - x0, y1 - y0
        L2 = dx * dx + dy * dy
        L = math.sqrt(L2) if L2 > 0 else 1.0
        nx, ny = -dy / L, dx / L
        nl = nx * LIGHT[0] + ny * LIGHT[1]
        rm = max(r0, r1) + 1.0
        xa, xb = int(math.floor(min(x0, x1) - rm)), int(math.ceil(max(x0, x1) + rm))
        ya, yb = int(math.floor(min(y0, y1) - rm)), int(math.ceil(max(y0, y1) + rm))
        R, G, B = self.r, self.g, self.b
        dr = r1 - r0
        for py in range(ya, yb + 1):
            row = (py & MASK) * TS
            qy = py + 0.5 - y0
            for px in range(xa, xb + 1):
                qx = px + 0.5 - x0
                t = (qx * dx + qy * dy) / L2 if L2 > 0 else 0.0
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                ex, ey = qx - t * dx, qy - t * dy
                d = math.sqrt(ex * ex + ey * ey)
                rad = r0 + dr * t
                a = rad + 0.5 - d
                if a <= 0.0:
                    continue
                if a > 1.0:
                    a = 1.0
                a *= alpha
                f = 1.0
                if lat:
                    s = (ex * nx + ey * ny) / (rad if rad > 0.5 else 0.5)
                    f = 1.0 + lat * s * nl
                k = row + (px & MASK)
                cr = (c0[0] + (c1[0] - c0[0]) * t) * f
                cg = (c0[1] + (c1[1] - c0[1]) * t) * f
                cb = (c0[2] + (c1[2] - c0[2]) * t) * f
                R[k] += (cr - R[k]) * a
                G[k] += (cg - G[k]) * a
                B[k] += (cb - B[k]) * a

    def disc(self, cx, cy, r, col, alpha=1.0, lat=0.0):
        """Round lump: brighter on the side facing the sun, darker at the rim."""
        R, G, B = self.r, self.g, self.b
        for py in range(int(math.floor(cy - r - 1.0)), int(math.ceil(cy + r + 1.0)) + 1):
            row = (py & MASK) * TS
            ey = py + 0.5 - cy
            for px in range(int(math.floor(cx - r - 1.0)), int(math.ceil(cx + r + 1.0)) + 1):
                ex = px + 0.5 - cx
                d = math.sqrt(ex * ex + ey * ey)
                a = r + 0.5 - d
                if a <= 0.0:
                    continue
                if a > 1.0:
                    a = 1.0
                a *= alpha
                u = d / r if d < r else 1.0
                f = (1.0 + lat * (ex * LIGHT[0] + ey * LIGHT[1]) / r) * (1.0 - 0.22 * u * u)
                k = row + (px & MASK)
                R[k] += (col[0] * f - R[k]) * a
                G[k] += (col[1] * f - G[k]) * a
                B[k] += (col[2] * f - B[k]) * a

    def line(self, x0, y0, x1, y1, col, alpha):
        """Thin (about 1 px) anti-aliased line by bilinear splats."""
        L = math.hypot(x1 - x0, y1 - y0)
        n = max(1, int(L * 1.6))
        R, G, B = self.r, self.g, self.b
        for s in range(n + 1):
            t = s / n
            x = x0 + (x1 - x0) * t - 0.5
            y = y0 + (y1 - y0) * t - 0.5
            ix, iy = int(math.floor(x)), int(math.floor(y))
            fx, fy = x - ix, y - iy
            for (ox, oy, w) in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)),
                                (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
                k = ((iy + oy) & MASK) * TS + ((ix + ox) & MASK)
                a = w * alpha * 0.75
                R[k] += (col[0] - R[k]) * a
                G[k] += (col[1] - G[k]) * a
                B[k] += (col[2] - B[k]) * a

    def modulate(self, field, amount):
        """Multiply by (1 + amount * (field - 0.5)), field in [0, 1]."""
        R, G, B = self.r, self.g, self.b
        for k in range(TS * TS):
            f = 1.0 + amount * (field[k] - 0.5)
            R[k] *= f
            G[k] *= f
            B[k] *= f

    def png(self):
        rows = []
        R, G, B = self.r, self.g, self.b
        for y in range(TS):
            o = y * TS
            row = bytearray(3 * TS)
            for x in range(TS):
                k = o + x
                v = int(R[k] + 0.5)
                row[3 * x] = 0 if v < 0 else (255 if v > 255 else v)
                v = int(G[k] + 0.5)
                row[3 * x + 1] = 0 if v < 0 else (255 if v > 255 else v)
                v = int(B[k] + 0.5)
                row[3 * x + 2] = 0 if v < 0 else (255 if v > 255 else v)
            rows.append(bytes(row))
        return png_encode(TS, TS, rows)


def png_encode(w, h, rows):
    """RGB8 PNG; each row filtered with Sub or Up, whichever is smaller."""
    out = []
    prev = bytes(3 * w)
    for row in rows:
        sub = bytes((a - b) & 255 for a, b in zip(row, b'\0\0\0' + row[:-3]))
        up = bytes((a - b) & 255 for a, b in zip(row, prev))
        cost_s = sum(v if v < 128 else 256 - v for v in sub)
        cost_u = sum(v if v < 128 else 256 - v for v in up)
        out.append(b'\x01' + sub if cost_s <= cost_u else b'\x02' + up)
        prev = row

    def chunk(t, data):
        return (struct.pack('>I', len(data)) + t + data
                + struct.pack('>I', zlib.crc32(t + data) & 0xffffffff))
    return (b'\x89PNG\r\n\x1a\n'
            + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 2, 0, 0, 0))
            + chunk(b'IDAT', zlib.compress(b''.join(out), 9))
            + chunk(b'IEND', b''))


def value_noise(rng, cells):
    """Periodic smooth value noise on a cells x cells lattice, values in [0,1]."""
    lat = [[rng.random() for _ in range(cells)] for _ in range(cells)]
    sc = cells / TS
    xi0, xi1, xf = [], [], []
    for x in range(TS):
        u = (x + 0.5) * sc
        i = int(u)
        f = u - i
        xi0.append(i % cells)
        xi1.append((i + 1) % cells)
        xf.append(f * f * (3 - 2 * f))
    out = []
    for y in range(TS):
        v = (y + 0.5) * sc
        j = int(v)
        f = v - j
        fy = f * f * (3 - 2 * f)
        r0, r1 = lat[j % cells], lat[(j + 1) % cells]
        row = [r0[a] + (r1[a] - r0[a]) * fy for a in range(cells)]
        out.extend(row[a] + (row[b] - row[a]) * t for a, b, t in zip(xi0, xi1, xf))
    return out


def fbm(rng, octaves):
    """Sum of value noises [(cells, weight), ...], normalised to [0, 1]."""
    tot = [0.0] * (TS * TS)
    wsum = 0.0
    for cells, w in octaves:
        f = value_noise(rng, cells)
        tot = [a + w * b for a, b in zip(tot, f)]
        wsum += w
    return [a / wsum for a in tot]


def jit(rng, col, amt):
    f = 1.0 + rng.uniform(-amt, amt)
    return (col[0] * f, col[1] * f, col[2] * f)


def mix(c0, c1, t):
    return tuple(a + (b - a) * t for a, b in zip(c0, c1))


def soil_base(rng, col, rough):
    cv = Canvas(col)
    cv.modulate(fbm(rng, [(4, 1.0), (16, 0.6), (64, 0.35), (128, 0.2)]), rough)
    # crumbs and small clods, lit from the sun side
    for _ in range(1400):
        x, y = rng.uniform(0, TS), rng.uniform(0, TS)
        r = rng.uniform(0.6, 2.2)
        c = jit(rng, col, 0.25)
        cv.disc(x - LIGHT[0] * r * 0.6, y - LIGHT[1] * r * 0.6, r,
                (col[0] * 0.5, col[1] * 0.5, col[2] * 0.5), 0.45)
        cv.disc(x, y, r, c, 0.9, 0.5)
    return cv


def tex_corn(rng):
    soil = (78.0, 58.0, 42.0)
    cv = soil_base(rng, soil, 0.45)
    # a little straw residue between the rows
    for _ in range(260):
        x, y = rng.uniform(0, TS), rng.uniform(0, TS)
        a = rng.uniform(0, math.pi)
        L = rng.uniform(4, 10)
        cv.line(x, y, x + L * math.cos(a), y + L * math.sin(a), (150, 130, 92), 0.6)
    rows, per_row = 8, 21
    spacing = TS / rows
    plants = []
    for k in range(rows):
        x0 = spacing * (k + 0.5) + rng.uniform(-1.5, 1.5)
        for m in range(per_row):
            y = TS * (m + rng.uniform(-0.25, 0.25)) / per_row
            plants.append((x0 + rng.uniform(-1.8, 1.8), y))
    rng.shuffle(plants)
    for (px, py) in plants:
        axis = math.pi * rng.choice((0.0, 0.0, 1.0)) + rng.uniform(-0.55, 0.55)
        nleaf = rng.randint(6, 9)
        base = (rng.uniform(46, 66), rng.uniform(96, 120), rng.uniform(34, 48))
        leaves = []
        for n in range(nleaf):
            side = math.pi * (n % 2)
            a = axis + side + rng.uniform(-0.45, 0.45) + (0.35 if n >= 4 else 0.0) * rng.choice((-1, 1))
            L = rng.uniform(15.0, 29.0) * (0.55 if n >= nleaf - 2 else 1.0)
            leaves.append((a, L, rng.uniform(2.5, 3.7), rng.uniform(-0.3, 0.3)))
        # shadow of the whole plant first
        for (a, L, w, bend) in leaves:
            xe, ye = px + L * math.cos(a) + 3.5, py + L * math.sin(a) + 4.5
            cv.capsule(px + 3.5, py + 4.5, xe, ye, 1.5, w * 0.7, (20, 16, 12), (20, 16, 12), 0.45)
        for (a, L, w, bend) in sorted(leaves, key=lambda q: -q[1]):
            col = jit(rng, base, 0.12)
            tip = (col[0] * 1.25 + 12, col[1] * 1.18, col[2] * 1.1)
            mid = (col[0] * 1.12, col[1] * 1.1, col[2] * 1.05)
            xm = px + 0.45 * L * math.cos(a)
            ym = py + 0.45 * L * math.sin(a)
            a2 = a + bend
            xe = xm + 0.55 * L * math.cos(a2)
            ye = ym + 0.55 * L * math.sin(a2)
            cv.capsule(px, py, xm, ym, 1.2, w, col, mid, 1.0, 0.35)
            cv.capsule(xm, ym, xe, ye, w, 0.3, mid, tip, 1.0, 0.35)
            mr = (min(255, col[0] * 1.6 + 30), min(255, col[1] * 1.35 + 20), col[2] * 1.3 + 10)
            cv.line(px, py, xm, ym, mr, 0.35)
            cv.line(xm, ym, xe * 0.8 + xm * 0.2, ye * 0.8 + ym * 0.2, mr, 0.3)
        cv.disc(px, py, 1.8, (120, 160, 60), 0.9, 0.3)
    return cv


def ears(rng, cv, rows, n_per_row, col, shadow, length, width, spread, awns=None):
    spacing = TS / rows
    items = []
    for k in range(rows):
        xc = spacing * (k + 0.5)
        for _ in range(n_per_row):
            items.append((xc + rng.gauss(0.0, spacing * 0.2), rng.uniform(0, TS)))
    rng.shuffle(items)
    wind = 1.35      # the heads lean roughly the same way (wind), radians
    for (x, y) in items:
        a = wind + rng.gauss(0.0, spread)
        L = rng.uniform(*length)
        w = rng.uniform(*width)
        c = jit(rng, col, 0.13)
        c = mix(c, (c[0] * 1.05, c[1] * 1.02, c[2] * 0.85), rng.random())
        ca, sa = math.cos(a), math.sin(a)
        x1, y1 = x + L * ca, y + L * sa
        cv.capsule(x + 2.0, y + 2.5, x1 + 2.0, y1 + 2.5, w, w * 0.7, shadow, shadow, 0.55)
        tipc = (c[0] * 1.12, c[1] * 1.1, c[2] * 1.05)
        cv.capsule(x, y, x1, y1, w * 0.85, w * 0.6, c, tipc, 1.0, 0.45)
        # grains: darker notches along the ear
        ng = int(L / 2.6)
        for g in range(1, ng):
            t = g / ng
            gx, gy = x + L * t * ca, y + L * t * sa
            cv.line(gx - w * 0.8 * sa, gy + w * 0.8 * ca, gx + w * 0.8 * sa, gy - w * 0.8 * ca,
                    (c[0] * 0.72, c[1] * 0.68, c[2] * 0.6), 0.35)
        if awns:
            acol, alen, na = awns
            for _ in range(na):
                t = rng.uniform(0.15, 1.0)
                bx, by = x + L * t * ca, y + L * t * sa
                aa = a + rng.gauss(0.0, 0.16)
                al = rng.uniform(*alen)
                cv.line(bx, by, bx + al * math.cos(aa), by + al * math.sin(aa), acol, 0.55)


def tex_wheat(rng):
    base = (112.0, 82.0, 36.0)
    cv = Canvas(base)
    cv.modulate(fbm(rng, [(8, 1.0), (32, 0.5), (128, 0.3)]), 0.35)
    rows = 16
    spacing = TS / rows
    # fine row furrows: darker between the rows
    R, G, B = cv.r, cv.g, cv.b
    for x in range(TS):
        u = (x / spacing) % 1.0
        f = 0.75 + 0.25 * math.cos(2.0 * math.pi * (u - 0.5))
        for y in range(TS):
            k = y * TS + x
            R[k] *= f
            G[k] *= f
            B[k] *= f
    # dry straw and leaves underneath
    for _ in range(2600):
        k = rng.randrange(rows)
        x = spacing * (k + 0.5) + rng.gauss(0, spacing * 0.22)
        y = rng.uniform(0, TS)
        a = 1.35 + rng.gauss(0, 0.5)
        L = rng.uniform(6, 16)
        cv.line(x, y, x + L * math.cos(a), y + L * math.sin(a),
                jit(rng, (196, 160, 92), 0.12), 0.8)
    ears(rng, cv, rows, 250, (222.0, 178.0, 88.0), (70, 50, 22), (8.0, 12.0), (1.9, 2.5), 0.35)
    cv.modulate(fbm(rng, [(3, 1.0), (6, 0.5)]), 0.22)
    return cv


def tex_barley(rng):
    base = (108.0, 104.0, 54.0)
    cv = Canvas(base)
    cv.modulate(fbm(rng, [(8, 1.0), (32, 0.5), (128, 0.3)]), 0.35)
    rows = 16
    spacing = TS / rows
    R, G, B = cv.r, cv.g, cv.b
    for x in range(TS):
        u = (x / spacing) % 1.0
        f = 0.78 + 0.22 * math.cos(2.0 * math.pi * (u - 0.5))
        for y in range(TS):
            k = y * TS + x
            R[k] *= f
            G[k] *= f
            B[k] *= f
    for _ in range(2200):
        k = rng.randrange(rows)
        x = spacing * (k + 0.5) + rng.gauss(0, spacing * 0.22)
        y = rng.uniform(0, TS)
        a = 1.35 + rng.gauss(0, 0.5)
        L = rng.uniform(8, 18)
        cv.line(x, y, x + L * math.cos(a), y + L * math.sin(a),
                jit(rng, (150, 165, 80), 0.12), 0.8)
    ears(rng, cv, rows, 150, (196.0, 198.0, 118.0), (60, 62, 28), (6.0, 9.0), (2.0, 2.6), 0.3,
         awns=((228, 226, 168), (12.0, 22.0), 9))
    cv.modulate(fbm(rng, [(3, 1.0), (6, 0.5)]), 0.2)
    return cv


def tex_soil(rng):
    col = (132.0, 98.0, 68.0)
    cv = Canvas(col)
    moist = fbm(rng, [(4, 1.0), (12, 0.6), (48, 0.35), (160, 0.25)])
    grain = [rng.random() for _ in range(TS * TS)]
    # furrows: 8 ridges per tile running along y, slightly wavy
    nf = 8
    per = TS / nf
    wob = [4.0 * math.sin(2.0 * math.pi * 2 * y / TS) + 2.0 * math.sin(2.0 * math.pi * 5 * y / TS + 1.0)
           for y in range(TS)]
    R, G, B = cv.r, cv.g, cv.b
    for y in range(TS):
        for x in range(TS):
            k = y * TS + x
            u = ((x + wob[y]) / per) % 1.0
            # ridge height profile (0 in the furrow bottom, 1 on the crest)
            h = 0.5 - 0.5 * math.cos(2.0 * math.pi * u)
            slope = math.sin(2.0 * math.pi * u)      # d h / d u (scaled)
            shade = 1.0 + 0.4 * slope * (-LIGHT[0])   # sun-facing sides lighter
            f = (0.62 + 0.38 * h) * shade * (0.82 + 0.36 * moist[k]) * (0.9 + 0.2 * grain[k])
            R[k] *= f
            G[k] *= f
            B[k] *= f * 0.97
    # clods, more on the crests: each a few overlapping lumps, lit on the sun
    # side with a shadow away from it
    for _ in range(1700):
        fk = rng.randrange(nf)
        y = rng.uniform(0, TS)
        x = per * (fk + 0.5 + rng.gauss(0.0, 0.22)) - wob[int(y) & MASK]
        r = rng.choice((1.0, 1.3, 1.6, 2.0, 2.4, 3.0, 3.6, 4.5)) * rng.uniform(0.8, 1.2)
        c = jit(rng, (146.0, 109.0, 76.0), 0.12)
        sh = (46, 33, 22)
        lumps = [(x, y, r)]
        for _ in range(rng.randint(1, 3)):
            a = rng.uniform(0, 2 * math.pi)
            lumps.append((x + 0.7 * r * math.cos(a), y + 0.7 * r * math.sin(a),
                          r * rng.uniform(0.45, 0.8)))
        for (lx, ly, lr) in lumps:
            ox, oy = -LIGHT[0] * lr * 0.7, -LIGHT[1] * lr * 0.7
            cv.disc(lx + ox, ly + oy, lr, sh, 0.45)
        for (lx, ly, lr) in lumps:
            cl = jit(rng, c, 0.06)
            cv.disc(lx, ly, lr, cl, 1.0, 0.6)
    # a few pale stones and straw bits
    for _ in range(120):
        x, y = rng.uniform(0, TS), rng.uniform(0, TS)
        r = rng.uniform(0.8, 1.8)
        c = jit(rng, (196, 182, 160), 0.08)
        cv.disc(x, y, r, c, 0.9, 0.4)
    for _ in range(90):
        x, y = rng.uniform(0, TS), rng.uniform(0, TS)
        a = rng.uniform(0, math.pi)
        L = rng.uniform(4, 9)
        cv.line(x, y, x + L * math.cos(a), y + L * math.sin(a), (190, 168, 120), 0.7)
    return cv


# ---------------------------------------------------------------------------
def main(argv):
    if len(argv) != 2:
        sys.stderr.write('usage: %s OUTDIR\n' % argv[0])
        return 2
    outdir = argv[1]
    os.makedirs(os.path.join(outdir, 'textures'), exist_ok=True)

    rng, parcels = make_parcels()
    # order parcels south to north, west to east; fids start at 1 with two
    # gaps (deleted features) so that fid != row index
    def key(p):
        ring = p['rings'][0][0]
        return (round(min(q[1] for q in ring) / 60.0), min(q[0] for q in ring))
    parcels.sort(key=key)
    fid = 0
    for k, p in enumerate(parcels):
        fid += 1
        if k in (9, 31):
            fid += 1
        p['fid'] = fid
        p['name'] = '%s field %d' % (OWNERS[k % len(OWNERS)], fid)
        if p['kind'] == 'split':
            p['name'] = 'Canal split field'
        elif p['kind'] == 'yard':
            p['name'] = 'Farmhouse field (yard excluded)'
        elif p['kind'] == 'garden':
            p['name'] = 'Walled garden'
        elif p['kind'] == 'orchard':
            p['name'] = 'Orchard field (around garden)'
    assign_areas(rng, parcels)
    write_parcels(os.path.join(outdir, 'parcels.gpkg'), parcels)

    pts = make_points()
    write_elevation(os.path.join(outdir, 'elevation.gpkg'), pts)

    for name, fn, seed in (('corn', tex_corn, 11), ('wheat', tex_wheat, 12),
                           ('barley', tex_barley, 13), ('soil', tex_soil, 14)):
        with open(os.path.join(outdir, 'textures', name + '.png'), 'wb') as f:
            f.write(fn(random.Random(SEED + seed)).png())

    with open(os.path.join(outdir, 'textures.csv'), 'w', newline='\n') as f:
        f.write('id,vegetation,path\n1,corn,textures/corn.png\n2,wheat,textures/wheat.png\n'
                '3,barley,textures/barley.png\n4,unused,textures/soil.png\n')
    sys.stderr.write('generate.py: %d parcels, %d elevation points, 4 textures in %s\n'
                     % (len(parcels), len(pts), outdir))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
