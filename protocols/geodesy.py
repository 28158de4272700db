"""Geodetic <-> local Cartesian (x east, y north, metres) about a scenario origin.

A local tangent plane on the WGS-84 ellipsoid: east uses the prime-vertical radius of
curvature N(lat0) cos(lat0), north the meridian radius M(lat0). Over the 100 km extents this
project plans on, the error against a full ENU conversion stays below 0.1 % of the offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WGS84_A = 6_378_137.0
WGS84_E2 = 6.694_379_990_14e-3


@dataclass(frozen=True)
class GeodeticOrigin:
    """The latitude and longitude (degrees) of local x = y = 0.

    Parameters
    ----------
    lat_deg : float
        Latitude, in (-90, 90) degrees.
    lon_deg : float
        Longitude, in [-180, 360] degrees.
    """

    lat_deg: float
    lon_deg: float

    def __post_init__(self) -> None:
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"origin latitude {self.lat_deg} is outside (-90, 90) degrees")
        if not -180.0 <= self.lon_deg <= 360.0:
            raise ValueError(f"origin longitude {self.lon_deg} is outside [-180, 360] degrees")

    def _radii(self) -> tuple[float, float]:
        phi = np.radians(self.lat_deg)
        s2 = np.sin(phi) ** 2
        n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * s2)
        m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
        return float(n * np.cos(phi)), float(m)

    def to_local(self, lat_deg: np.ndarray, lon_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Latitude/longitude to local metres.

        Parameters
        ----------
        lat_deg, lon_deg : array_like
            Degrees.

        Returns
        -------
        x, y : ndarray
            Metres east and north of the origin.
        """
        east_radius, north_radius = self._radii()
        dlon = (np.asarray(lon_deg, dtype=float) - self.lon_deg + 180.0) % 360.0 - 180.0
        dlat = np.asarray(lat_deg, dtype=float) - self.lat_deg
        return np.radians(dlon) * east_radius, np.radians(dlat) * north_radius

    def to_geodetic(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local metres to latitude/longitude.

        Parameters
        ----------
        x, y : array_like
            Metres east and north of the origin.

        Returns
        -------
        lat, lon : ndarray
            Degrees, the longitude in [-180, 180).
        """
        east_radius, north_radius = self._radii()
        lat = self.lat_deg + np.degrees(np.asarray(y, dtype=float) / north_radius)
        lon = self.lon_deg + np.degrees(np.asarray(x, dtype=float) / east_radius)
        return lat, (lon + 180.0) % 360.0 - 180.0
