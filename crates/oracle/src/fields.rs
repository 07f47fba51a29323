//! What the planner needs to know about a field beyond its value: its Jacobian
//! (for the adjoint), a bound on its magnitude (for the lower bound) and
//! whether it is uniform (for the exact planner).

use disturbances::Field;

/// The Jacobian of `field` at `(x, y)`: `[[∂d_x/∂x, ∂d_x/∂y], [∂d_y/∂x, ∂d_y/∂y]]`.
///
/// It matches [`Field::at`] variant by variant (a sum adds its terms'
/// Jacobians). At the centre of a swirl, where the field is discontinuous and
/// [`Field::at`] returns zero, the Jacobian is defined as zero too.
///
/// ```
/// use disturbances::Field;
/// use oracle::field_jacobian;
///
/// // A horizontal current varies only across its axis: ∂d_x/∂y alone is non-zero.
/// let current = Field::named("current_h").unwrap();
/// let [[dxdx, dxdy], [dydx, dydy]] = field_jacobian(&current, 0.0, 8.0);
/// assert!(dxdy < 0.0 && dxdx == 0.0 && dydx == 0.0 && dydy == 0.0);
/// ```
pub fn field_jacobian(field: &Field, x: f64, y: f64) -> [[f64; 2]; 2] {
    match *field {
        Field::Zero | Field::Constant { .. } => [[0.0; 2]; 2],
        Field::Swirl { b, x0, y0 } => {
            // d = b/r · (e_y, −e_x) with e = (x − x0, y − y0), r = |e|:
            // ∂(e_y/r)/∂e_x = −e_x e_y/r³, ∂(e_y/r)/∂e_y = e_x²/r³,
            // ∂(e_x/r)/∂e_x = e_y²/r³,     ∂(e_x/r)/∂e_y = −e_x e_y/r³.
            let ex = x - x0;
            let ey = y - y0;
            let r_squared = ex * ex + ey * ey;
            if r_squared == 0.0 || !r_squared.is_normal() {
                // At (or within ~1e-154 of) the centre the derivative does
                // not exist or overflows; the planner steers clear anyway.
                return [[0.0; 2]; 2];
            }
            let r = r_squared.sqrt();
            let scale = b / (r_squared * r);
            [
                [-scale * ex * ey, scale * ex * ex],
                [-scale * ey * ey, scale * ex * ey],
            ]
        }
        Field::CurrentH { c, y0, w } => {
            // d_x = c · exp(−e²/w²) with e = y − y0: ∂d_x/∂y = d_x · (−2e/w²).
            let e = y - y0;
            let value = c * (-(e * e) / (w * w)).exp();
            [[0.0, value * (-2.0 * e / (w * w))], [0.0, 0.0]]
        }
        Field::CurrentV { c, x0, w } => {
            // d_y = c · exp(−e²/w²) with e = x − x0: ∂d_y/∂x = d_y · (−2e/w²).
            let e = x - x0;
            let value = c * (-(e * e) / (w * w)).exp();
            [[0.0, 0.0], [value * (-2.0 * e / (w * w)), 0.0]]
        }
        Field::Sum(ref fields) => fields.iter().fold([[0.0; 2]; 2], |sum, term| {
            let j = field_jacobian(term, x, y);
            [
                [sum[0][0] + j[0][0], sum[0][1] + j[0][1]],
                [sum[1][0] + j[1][0], sum[1][1] + j[1][1]],
            ]
        }),
    }
}

/// A convex set that contains every value of a field: a box
/// `[x_lo, x_hi] × [y_lo, y_hi]` plus a disc of radius `disc` about the
/// origin (their Minkowski sum). The swirl's values lie on a circle, the
/// currents' on a segment along their direction, a constant's at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FieldHull {
    /// `[[x_lo, x_hi], [y_lo, y_hi]]`.
    pub boxed: [[f64; 2]; 2],
    /// The radius of the disc added to the box.
    pub disc: f64,
}

impl FieldHull {
    /// The hull of `field`'s values over the whole plane (of a sum, the sum
    /// of its terms' hulls).
    pub fn of(field: &Field) -> FieldHull {
        let point = |x: f64, y: f64| FieldHull {
            boxed: [[x, x], [y, y]],
            disc: 0.0,
        };
        let span = |c: f64| [c.min(0.0), c.max(0.0)];
        match *field {
            Field::Zero => point(0.0, 0.0),
            Field::Constant { .. } => {
                let [x, y] = field.at(0.0, 0.0);
                point(x, y)
            }
            Field::Swirl { b, .. } => FieldHull {
                disc: b.abs(),
                ..point(0.0, 0.0)
            },
            Field::CurrentH { c, .. } => FieldHull {
                boxed: [span(c), [0.0, 0.0]],
                disc: 0.0,
            },
            Field::CurrentV { c, .. } => FieldHull {
                boxed: [[0.0, 0.0], span(c)],
                disc: 0.0,
            },
            Field::Sum(ref fields) => {
                fields
                    .iter()
                    .map(FieldHull::of)
                    .fold(point(0.0, 0.0), |sum, term| FieldHull {
                        boxed: [
                            [
                                sum.boxed[0][0] + term.boxed[0][0],
                                sum.boxed[0][1] + term.boxed[0][1],
                            ],
                            [
                                sum.boxed[1][0] + term.boxed[1][0],
                                sum.boxed[1][1] + term.boxed[1][1],
                            ],
                        ],
                        disc: sum.disc + term.disc,
                    })
            }
        }
    }
}

/// Whether `field` is the same everywhere (zero, constant, or a sum of
/// those, or of terms of strength zero): then the dynamics are affine in the
/// headings and the planner is exact.
pub fn is_uniform(field: &Field) -> bool {
    match *field {
        Field::Zero | Field::Constant { .. } => true,
        Field::Swirl { b, .. } => b == 0.0,
        Field::CurrentH { c, .. } | Field::CurrentV { c, .. } => c == 0.0,
        Field::Sum(ref fields) => fields.iter().all(is_uniform),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields() -> Vec<Field> {
        vec![
            Field::Zero,
            Field::named("constant").unwrap(),
            Field::named("swirl").unwrap(),
            Field::named("current_h").unwrap(),
            Field::named("current_v").unwrap(),
            Field::Swirl {
                b: -1.5,
                x0: -2.0,
                y0: 3.0,
            },
            Field::CurrentH {
                c: -0.7,
                y0: -1.0,
                w: -2.0,
            },
            Field::Sum(vec![
                Field::named("swirl").unwrap(),
                Field::named("current_v").unwrap(),
                Field::Sum(vec![Field::named("current_h").unwrap()]),
            ]),
        ]
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let h = 1e-6;
        let points = [
            (0.3, -2.0),
            (7.0, 4.0),
            (-9.5, 8.2),
            (5.2, 1.1),
            (12.0, -30.0),
        ];
        for field in fields() {
            for &(x, y) in &points {
                let jacobian = field_jacobian(&field, x, y);
                let ddx = {
                    let (plus, minus) = (field.at(x + h, y), field.at(x - h, y));
                    [
                        (plus[0] - minus[0]) / (2.0 * h),
                        (plus[1] - minus[1]) / (2.0 * h),
                    ]
                };
                let ddy = {
                    let (plus, minus) = (field.at(x, y + h), field.at(x, y - h));
                    [
                        (plus[0] - minus[0]) / (2.0 * h),
                        (plus[1] - minus[1]) / (2.0 * h),
                    ]
                };
                let numeric = [[ddx[0], ddy[0]], [ddx[1], ddy[1]]];
                for row in 0..2 {
                    for col in 0..2 {
                        let (got, want) = (jacobian[row][col], numeric[row][col]);
                        assert!(
                            (got - want).abs() < 1e-7 * (1.0 + want.abs()),
                            "{field:?} at ({x}, {y}): J[{row}][{col}] = {got}, differences say {want}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn hulls_contain_every_value() {
        for field in fields() {
            let hull = FieldHull::of(&field);
            for i in 0..400 {
                let (x, y) = (-20.0 + 0.1 * i as f64, 15.0 - 0.085 * i as f64);
                let [dx, dy] = field.at(x, y);
                // Distance from the value to the box, at most the disc's radius.
                let gap_x = (hull.boxed[0][0] - dx).max(dx - hull.boxed[0][1]).max(0.0);
                let gap_y = (hull.boxed[1][0] - dy).max(dy - hull.boxed[1][1]).max(0.0);
                assert!(
                    gap_x.hypot(gap_y) <= hull.disc + 1e-12,
                    "{field:?} at ({x}, {y})"
                );
            }
        }
    }

    #[test]
    fn swirl_centre_has_a_zero_jacobian() {
        let swirl = Field::named("swirl").unwrap();
        assert_eq!(field_jacobian(&swirl, 5.0, 1.0), [[0.0; 2]; 2]);
    }

    #[test]
    fn bounds_hold_and_uniform_fields_are_recognised() {
        for field in fields() {
            let bound = field.peak_magnitude();
            for i in 0..200 {
                let (x, y) = (-20.0 + 0.2 * i as f64, 15.0 - 0.17 * i as f64);
                let [dx, dy] = field.at(x, y);
                assert!((dx * dx + dy * dy).sqrt() <= bound + 1e-12, "{field:?}");
            }
        }
        assert!(is_uniform(&Field::Zero));
        assert!(is_uniform(&Field::Sum(vec![
            Field::named("constant").unwrap(),
            Field::Swirl {
                b: 0.0,
                x0: 1.0,
                y0: 1.0
            }
        ])));
        assert!(!is_uniform(&Field::named("swirl").unwrap()));
        assert!(!is_uniform(&Field::Sum(vec![
            Field::Zero,
            Field::named("current_v").unwrap()
        ])));
    }
}
