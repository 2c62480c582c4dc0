//! The case's sea: its spectrum or regular wave drawn into components, and its label.

use super::*;

/// The sea of the case, with directions in {n}: the case's relative directions taken from the
/// set-point heading.
pub fn build_sea(case: &CaseConfig) -> Result<(Sea, f64, f64, SpectrumLabel, SeaKind), CaseError> {
    let heading = case.dp.setpoint_rad()[2];
    let chi = case.sea.direction_deg().to_radians() + heading;
    let sea_err = |e| CaseError::Sea(e, case.id.clone());
    let (hs, tp) = case.sea.labelled();
    match &case.sea {
        SeaConfig::Calm {} => {
            let label = SpectrumLabel {
                name: "calm".into(),
                gamma: None,
                components: Some(0),
                realisation: None,
                ..Default::default()
            };
            Ok((
                Sea {
                    direction: chi,
                    components: Vec::new(),
                },
                hs,
                tp,
                label,
                SeaKind::Regular,
            ))
        }
        SeaConfig::Regular {
            height_m,
            period_s,
            phase_rad,
            ..
        } => {
            let sea = Sea::regular(*height_m, *period_s, chi, *phase_rad).map_err(sea_err)?;
            let label = SpectrumLabel {
                name: "regular".into(),
                gamma: None,
                components: Some(1),
                realisation: None,
                ..Default::default()
            };
            Ok((sea, hs, tp, label, SeaKind::Regular))
        }
        SeaConfig::Irregular {
            spectrum,
            realisation,
            ..
        } => {
            let seed: u64 = rand::Rng::random(&mut stream(case.seed, STREAM_SEA));
            let sea = Sea::irregular(spectrum, *realisation, chi, seed).map_err(sea_err)?;
            let label = SpectrumLabel {
                name: spectrum.label_name().into(),
                gamma: spectrum.gamma(),
                components: Some(realisation.component_count() as u32),
                realisation: Some(realisation.label()),
                ..Default::default()
            };
            Ok((sea, hs, tp, label, SeaKind::Irregular))
        }
        SeaConfig::ShortCrested {
            spectrum,
            realisation,
            spreading,
            ..
        } => {
            let seed: u64 = rand::Rng::random(&mut stream(case.seed, STREAM_SEA));
            let directions: u64 = rand::Rng::random(&mut stream(case.seed, STREAM_SEA_DIRECTIONS));
            let sea = Sea::irregular(spectrum, *realisation, chi, seed)
                .and_then(|sea| sea.spread(*spreading, directions))
                .map_err(sea_err)?;
            let label = SpectrumLabel {
                name: spectrum.label_name().into(),
                gamma: spectrum.gamma(),
                components: Some(sea.components.len() as u32),
                realisation: Some(realisation.label()),
                spreading: Some(*spreading),
                systems: Vec::new(),
            };
            Ok((sea, hs, tp, label, SeaKind::Irregular))
        }
        SeaConfig::TwoPeaked {
            wind_sea,
            swell,
            realisation,
        } => {
            // Wind sea first, then swell, from the sea stream and the directions stream; a
            // direction seed is drawn for each system whether it is spread or not.
            let (mut seeds, mut directions) = (
                stream(case.seed, STREAM_SEA),
                stream(case.seed, STREAM_SEA_DIRECTIONS),
            );
            let mut realise = |system: &WaveSystem, field: &str| -> Result<Sea, CaseError> {
                let (seed, spread_seed): (u64, u64) =
                    (rand::Rng::random(&mut seeds), rand::Rng::random(&mut directions));
                if !system.direction_deg.is_finite() {
                    return Err(CaseError::Field {
                        id: case.id.clone(),
                        field: format!("sea.{field}.direction_deg"),
                        problem: "must be a finite number".into(),
                    });
                }
                let chi = system.direction_deg.to_radians() + heading;
                let sea = Sea::irregular(&system.spectrum, *realisation, chi, seed).map_err(sea_err)?;
                match system.spreading {
                    Some(s) => sea.spread(s, spread_seed).map_err(sea_err),
                    None => Ok(sea),
                }
            };
            let parts = [realise(wind_sea, "wind_sea")?, realise(swell, "swell")?];
            let sea = Sea::superpose(&parts, chi);
            let swell_dominant = seas::swell_dominates(wind_sea, swell);
            let system_label = |system: &WaveSystem, role: &str, dominant: bool| WaveSystemLabel {
                role: role.into(),
                hs: system.spectrum.hs(),
                tp: system.spectrum.tp(),
                direction_deg: system.direction_deg.rem_euclid(360.0),
                name: system.spectrum.label_name().into(),
                gamma: system.spectrum.gamma(),
                spreading: system.spreading,
                peak_density: system.peak_density(),
                dominant,
            };
            let label = SpectrumLabel {
                name: "two-peaked".into(),
                gamma: None,
                components: Some(sea.components.len() as u32),
                realisation: Some(realisation.label()),
                spreading: None,
                systems: vec![
                    system_label(wind_sea, "wind-sea", !swell_dominant),
                    system_label(swell, "swell", swell_dominant),
                ],
            };
            Ok((sea, hs, tp, label, SeaKind::Irregular))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Validation of the case
// ---------------------------------------------------------------------------------------------
