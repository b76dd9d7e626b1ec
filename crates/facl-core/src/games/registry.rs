//! The games, listed once: a game's `kind` in a task file, its parameter table and its `Game`.
//! Adding a game is its module beside this one, its shader in `shaders/games/`, one line of
//! `games!` below, and a task file in `configs/` (which the tests and the kernel validation
//! pick up by reading the folder).

use serde::{Deserialize, Serialize};

use super::chauffeur::ChauffeurParams;
use super::lake::LakeParams;
use super::pursuit::PursuitParams;
use super::territory::TerritoryParams;
use super::{Chauffeur, Game, Lake, Pursuit, Territory};
use crate::error::KeyError;

/// The games, one line each: the `kind` of its `[game]` table, then its variant of
/// `GameSection` (holding its parameter table) and of `GameInstance` (holding the game).
macro_rules! games {
    ($($kind:literal => $variant:ident($params:ty, $game:ty)),+ $(,)?) => {
        /// `[game]`: which game (`kind`) and its parameters.
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", try_from = "toml::Table")]
        pub enum GameSection {
            $(
                /// The parameter table of the game of this `kind` (its `[game]` less `kind`).
                #[serde(rename = $kind)] $variant($params)
            ),+
        }

        impl GameSection {
            /// Every game's `kind`, in `games!` order: the values `[game] kind` accepts, listed in
            /// its errors.
            pub const KINDS: &[&str] = &[$($kind),+];

            /// The section of a game `kind` from the rest of its table; `None` for an unknown kind.
            fn of_kind(kind: &str, rest: toml::Table) -> Option<Result<Self, KeyError>> {
                match kind {
                    $($kind => Some(typed_game(rest).map(Self::$variant)),)+
                    _ => None,
                }
            }

            /// The keys of a game `kind`'s parameter table (its defaults' keys).
            fn keys_of(kind: &str) -> Vec<String> {
                let table = match kind {
                    $($kind => toml::Table::try_from(<$params>::default()).unwrap_or_default(),)+
                    _ => toml::Table::new(),
                };
                table.keys().cloned().collect()
            }

            /// The game these parameters build (`Pursuit::new`, `Territory::new`).
            pub fn instance(&self) -> GameInstance {
                match self {
                    $(Self::$variant(p) => GameInstance::$variant(<$game>::new(p.clone())),)+
                }
            }
        }

        /// The game of a task.
        #[derive(Clone, Debug, PartialEq)]
        pub enum GameInstance {
            $(
                /// The game of this `kind`, built from its parameter table.
                $variant($game)
            ),+
        }

        impl GameInstance {
            /// The game behind the `Game` trait, as the engines and reports use it.
            pub fn as_game(&self) -> &dyn Game {
                match self {
                    $(Self::$variant(g) => g,)+
                }
            }

            /// The game's `kind`, as its task file's `[game]` table names it.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => $kind,)+
                }
            }
        }
    };
}

games! {
    "pursuit" => Pursuit(PursuitParams, Pursuit),
    "territory" => Territory(TerritoryParams, Territory),
    "chauffeur" => Chauffeur(ChauffeurParams, Chauffeur),
    "lake" => Lake(LakeParams, Lake),
}

/// A game's parameter table, naming the full key path of any problem (serde's tagged enums
/// lose it).
fn typed_game<T: serde::de::DeserializeOwned>(rest: toml::Table) -> Result<T, KeyError> {
    serde_path_to_error::deserialize(toml::Value::Table(rest)).map_err(|e| {
        KeyError::new(
            format!("game.{}", e.path()),
            crate::error::plain_types(e.into_inner().message().trim()),
        )
    })
}

impl GameSection {
    /// Parses a `[game]` table by its `kind`.
    pub fn parse(mut table: toml::Table) -> Result<Self, KeyError> {
        let allowed = format!("allowed: {}", Self::KINDS.join(", "));
        match table.remove("kind") {
            Some(toml::Value::String(kind)) => {
                let keys: Vec<String> = table.keys().cloned().collect();
                let parsed = Self::of_kind(&kind, table).unwrap_or_else(|| {
                    Err(KeyError::new(
                        "game.kind",
                        format!("unknown game \"{kind}\"; {allowed}"),
                    ))
                });
                parsed.map_err(|e| Self::of_another_kind(&kind, &keys).unwrap_or(e))
            }
            Some(other) => Err(KeyError::new(
                "game.kind",
                format!("unknown game {other}; {allowed}"),
            )),
            None => Err(KeyError::new("game.kind", format!("missing; {allowed}"))),
        }
    }
}

impl GameSection {
    /// A `[game]` table of another game than its `kind` (as `--set game.kind=territory` on a
    /// pursuit task makes) is the kind's error, not that of the first key the kind lacks.
    fn of_another_kind(kind: &str, keys: &[String]) -> Option<KeyError> {
        if !Self::KINDS.contains(&kind) {
            return None;
        }
        let own = Self::keys_of(kind);
        let foreign = keys.iter().find(|k| !own.contains(k))?;
        let other = Self::KINDS
            .iter()
            .find(|other| **other != kind && Self::keys_of(other).contains(foreign))?;
        Some(KeyError::new(
            "game.kind",
            format!(
                "\"{kind}\" does not take [game]'s `{foreign}`, a key of {other}: another game \
                 is another task file, with that game's [game] table"
            ),
        ))
    }
}

impl TryFrom<toml::Table> for GameSection {
    type Error = String;

    fn try_from(table: toml::Table) -> Result<Self, String> {
        Self::parse(table).map_err(|e| format!("{}: {}", e.key, e.message))
    }
}
