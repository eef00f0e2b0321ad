//! The app's screens, in the order the job goes, with their names on the navigation and for
//! `--view`; [`Screen::ALL`] is made from the same list as the enum, so it cannot miss one.

/// Declares [`Screen`] and [`Screen::ALL`] from one list of variants.
macro_rules! screens {
    ($(#[$meta:meta])* pub enum Screen { $($(#[$variant_meta:meta])* $variant:ident,)+ }) => {
        $(#[$meta])*
        pub enum Screen {
            $($(#[$variant_meta])* $variant,)+
        }

        impl Screen {
            /// Every screen, in the order of the navigation.
            pub const ALL: [Screen; [$(Screen::$variant),+].len()] = [$(Screen::$variant),+];
        }
    };
}

screens! {
    /// The screens, in the order the job goes.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Screen {
        Cell,
        Commissioning,
        Perpendicularity,
        Reference,
        Calibrate,
        Troubleshoot,
        /// The recorded runs per tool and their drift (not a step of the job).
        History,
    }
}

impl Screen {
    /// The name on the navigation button.
    pub fn title(self) -> &'static str {
        match self {
            Screen::Cell => "1 Cell",
            Screen::Commissioning => "2 Sensor commissioning",
            Screen::Perpendicularity => "3 Perpendicularity",
            Screen::Reference => "4 Reference tool",
            Screen::Calibrate => "5 Calibrate / Check",
            Screen::Troubleshoot => "6 Troubleshoot",
            Screen::History => "History",
        }
    }

    /// The name used by `--view`.
    pub fn view_name(self) -> &'static str {
        match self {
            Screen::Cell => "cell",
            Screen::Commissioning => "commissioning",
            Screen::Perpendicularity => "perpendicularity",
            Screen::Reference => "reference",
            Screen::Calibrate => "calibrate",
            Screen::Troubleshoot => "troubleshoot",
            Screen::History => "history",
        }
    }

    pub fn from_view_name(name: &str) -> Option<Screen> {
        Screen::ALL.into_iter().find(|s| s.view_name() == name)
    }
}

#[cfg(test)]
mod tests {
    use super::Screen;

    #[test]
    fn every_screen_is_listed_once_with_its_own_names() {
        // ALL is the enum's own list; what is left to check is that the names are distinct
        // and lead back to their screen.
        for (i, screen) in Screen::ALL.into_iter().enumerate() {
            assert_eq!(Screen::from_view_name(screen.view_name()), Some(screen));
            for other in &Screen::ALL[i + 1..] {
                assert_ne!(screen, *other);
                assert_ne!(screen.title(), other.title());
            }
        }
        // Serialised as --view names them, so a session or script can name a screen.
        for screen in Screen::ALL {
            assert_eq!(
                serde_json::to_value(screen).ok(),
                Some(serde_json::Value::String(screen.view_name().into()))
            );
        }
    }
}
